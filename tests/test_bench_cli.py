"""The bench/ scripts speak the commands' language: every flag has help, and a flag means what it means on
the commands (one type, one count of values) and on every other script. In the TensorFlow suite: the
training benchmark's script imports TensorFlow."""

from fixtures import bench_flags, command_flags, flag_kind


def test_every_bench_flag_has_help():
    missing = [f"{script} {'/'.join(action.option_strings)}" for script, action in bench_flags() if not action.help]
    assert not missing, f"flags without help: {missing}"


def test_a_bench_flag_means_what_the_same_flag_means_on_the_commands_and_the_other_scripts():
    kinds = {}
    for where, action in [*command_flags(), *bench_flags()]:
        flag = action.option_strings[0]  # its name: an old name kept as an alias is not checked
        kinds.setdefault(flag, {}).setdefault(flag_kind(action), []).append(where)
    twice = {flag: found for flag, found in kinds.items() if len(found) > 1}
    assert not twice, f"flags with two meanings: {twice}"
