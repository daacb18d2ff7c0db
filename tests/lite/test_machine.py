"""The machine line printed beside every timing names the vector units int8 timings depend on."""

from navseg_keras.lite.core import machine


def test_the_strongest_unit_of_each_group_is_named_and_none_when_none():
    assert machine.vector_extensions("fpu sse2 avx2 avx512f avx512_vnni amx_int8 amx_tile") == ["AMX", "AVX-512 VNNI"]
    assert machine.vector_extensions("fpu sse2 avx2 fma") == ["AVX2"]
    assert machine.vector_extensions("fp asimd asimddp") == ["Arm dot product"]
    assert machine.vector_extensions("fpu sse2") == []


def test_the_line_has_the_cpu_its_units_and_the_cores(monkeypatch):
    monkeypatch.setattr(machine, "cpu_name", lambda: "AMD EPYC")
    monkeypatch.setattr(machine, "vector_extensions", lambda: ["AVX2"])
    assert machine.machine_line().startswith("AMD EPYC (AVX2), ") and machine.machine_line().endswith(" cores")
    monkeypatch.setattr(machine, "vector_extensions", lambda: [])
    assert machine.machine_line().startswith("AMD EPYC, ")
