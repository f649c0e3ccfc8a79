"""The command line through Typer's runner with random option values: exit 0 or 2, never a traceback,
and on 2 one 'Error:' line on stderr.

Every command gets a random subset of its own options with values typed as a user might
(numbers at their edges, any text, the words the configs know, comma lists), now and then an
unknown option or a missing value. It runs in an empty folder, so nothing it reads exists;
`collect`, `track` and `reproduce`, which need no input file, stop where their work would
begin (their config built and checked): the property is about parsing and checking options.
"""

from __future__ import annotations

import pytest
import typer
from hypothesis import event, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.errors import UserInputError
from tests.fuzz.strategies import TEXT, WORDS, examples, number_text

GROUP = typer.main.get_command(app)
COMMANDS = sorted(GROUP.commands)
STOPPED = "stopped where the work begins"
runner = CliRunner()


def stop(*args, **kwargs):
    raise UserInputError(STOPPED)


@pytest.fixture
def no_work(monkeypatch, tmp_path):
    import deeptrack_cli.data.collect as collect_stage  # the command imports it when it runs
    import deeptrack_cli.reproduce.pipeline as pipeline
    import deeptrack_cli.track.session as session
    import deeptrack_cli.train.dagger  # noqa: F401  (binds the real collect before it is stopped here)

    monkeypatch.setattr(collect_stage, "collect", stop)
    monkeypatch.setattr(session, "track", stop)
    monkeypatch.setattr(pipeline, "reproduce", stop)
    monkeypatch.chdir(tmp_path)


VALUES = st.one_of(number_text(), number_text(), TEXT, st.sampled_from(WORDS),
                   st.lists(number_text(), min_size=1, max_size=4).map(",".join))


def arguments(command) -> st.SearchStrategy[list[str]]:
    """Some of ``command``'s options with values, in a random order, now and then a wrong one."""
    parts = []
    for param in command.params:
        if param.name == "help":
            continue
        if param.param_type_name == "argument":
            parts.append(VALUES.map(lambda value: [value]))
        elif getattr(param, "is_flag", False):
            parts.append(st.sampled_from([[], *([flag] for flag in (*param.opts, *param.secondary_opts))]))
        else:
            with_value = VALUES.map(lambda value, flag=param.opts[0]: [flag, value])
            parts.append(st.one_of(st.just([]), st.just([]), with_value))
    extra = st.sampled_from([[], [], [], ["--bogus"], ["--epochs"], ["--", "x"], ["-x"]])
    return st.tuples(st.permutations(parts).flatmap(lambda ps: st.tuples(*ps)), extra).map(
        lambda drawn: [word for part in drawn[0] for word in part] + drawn[1])


@pytest.mark.parametrize("name", COMMANDS)
@settings(max_examples=examples(40))
@given(data=st.data())
def test_random_options_exit_0_or_2_with_one_line(name, no_work, data):
    args = data.draw(arguments(GROUP.commands[name]), label="args")
    result = runner.invoke(app, [name, *args], prog_name="deeptrack")
    assert result.exception is None or isinstance(result.exception, SystemExit), (args, result.exception)
    assert result.exit_code in (0, 2), (args, result.output)
    if result.exit_code == 2:
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("Error: "), (args, result.stderr)
        event("config accepted, stopped at the work" if STOPPED in lines[0] else "refused with one line")
