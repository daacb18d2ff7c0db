"""Checks that the base install, [train], [openvino], [adapt], [ros], [zenoh] and [foxglove] resolve to wheels for linux aarch64 (Jetson, Raspberry Pi).

pip evaluates environment markers against the machine it runs on, so this script evaluates
pyproject.toml's markers for the target first, then asks pip to resolve the result with
``--only-binary=:all:`` for each Python version. pip takes ``--platform`` tags literally, so every
manylinux tag from 2_17 to 2_35 is listed. ``--dry-run`` reads wheel metadata without downloading.
"""

import json
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]
PYTHONS = ("3.10", "3.11")
PLATFORMS = [f"manylinux_2_{minor}_aarch64" for minor in range(17, 36)] + ["manylinux2014_aarch64"]


def requirements_for(python, extra):
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = list(project["dependencies"])
    if extra:
        wanted += [r for r in project["optional-dependencies"][extra] if not r.startswith("navseg-keras")]
    env = {"platform_machine": "aarch64", "sys_platform": "linux", "platform_system": "Linux",
           "python_version": python, "python_full_version": f"{python}.0", "implementation_name": "cpython",
           "platform_python_implementation": "CPython", "os_name": "posix", "extra": ""}
    kept = []
    for text in wanted:
        requirement = Requirement(text)
        if requirement.marker is None or requirement.marker.evaluate(env):
            requirement.marker = None
            kept.append(str(requirement))
    return kept


def resolve(python, requirements):
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report.json"
        command = [sys.executable, "-m", "pip", "install", "--quiet", "--dry-run", "--ignore-installed",
                   "--only-binary=:all:", "--implementation", "cp", "--python-version", python,
                   "--target", str(Path(tmp) / "target"), "--report", str(report),
                   *[arg for tag in PLATFORMS for arg in ("--platform", tag)], *requirements]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            return None, result.stderr.strip().splitlines()[-1:]
        installs = json.loads(report.read_text())["install"]
        return {i["metadata"]["name"]: i["download_info"]["url"].rsplit("/", 1)[-1] for i in installs}, []


def main():
    failed = False
    for extra in (None, "train", "openvino", "adapt", "ros", "zenoh", "foxglove"):
        for python in PYTHONS:
            requirements = requirements_for(python, extra)
            wheels, error = resolve(python, requirements)
            label = f"linux aarch64, Python {python}, {'base install' if extra is None else '[' + extra + ']'}"
            if wheels is None:
                failed = True
                print(f"FAIL {label}: {' '.join(error)}")
                continue
            key = [name for name in wheels if name.lower() in ("ai-edge-litert", "tensorflow", "opencv-python-headless")]
            print(f"ok   {label}: {len(wheels)} wheels, e.g. " + ", ".join(wheels[k] for k in key))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
