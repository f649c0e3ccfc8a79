"""Every command's every output option against the paths that would lose a file (issue 43, points 2-4).

A command, one of its output options and one bad case are drawn: the command's own input, a
path under a plain file, a folder that is not writable, an empty or blank name, a name with a
NUL, an existing folder where a file goes, an existing file where the command needs
--overwrite. Each must be one 'Error:' line naming the option, exit 2, and every file in the
folder byte for byte as it was (no parts folder, no run folder, no temporary file left).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from tests.fuzz.strategies import examples
from tests.test_bad_input import snapshot
from tests.test_hardening import one_line

runner = CliRunner()
TINY = ["--image-size", "64x48", "--workers", "1"]
# command -> (its arguments with the inputs it reads; its output options: 'file' or 'folder'; its input files)
COMMANDS = {
    "collect": (["--positions", "1", "--pairs", "1", *TINY], {"--out": "file"}, ()),
    "info": (["d.h5"], {"--gallery": "image"}, ("d.h5",)),
    "relabel": (["--data", "d.h5", "--classes", "grid16"], {"--out": "file"}, ("d.h5",)),
    "split": (["--data", "d.h5", "--folds", "3"], {"--out": "file"}, ("d.h5",)),
    "train": (["--data", "d.h5", "--preset", "tiny", "--epochs", "1"], {"--out": "folder"}, ("d.h5",)),
    "cv": (["--data", "d.h5", "--preset", "tiny", "--epochs", "1", "--folds", "3"], {"--out": "folder"}, ("d.h5",)),
    "evaluate": (["--model", "m.pt", "--data", "d.h5"],
                 {"--json": "file", "--confusion": "plot", "--scatter": "plot", "--gallery": "image"},
                 ("d.h5", "m.pt")),
    "baseline": (["--data", "d.h5", "--folds", "3"], {"--out": "folder"}, ("d.h5",)),
    "track": (["--model", "m.pt", "--episodes", "1"], {"--out": "folder"}, ("m.pt",)),
    "export": (["--model", "m.pt"], {"--out": "file"}, ("m.pt",)),
    "reproduce": (["--quick"], {"--out": "folder"}, ()),
}
OVERWRITE = ("collect", "relabel", "export")  # the commands whose existing output needs --overwrite
CASES = ("the input", "under a file", "read-only folder", "empty", "blank", "NUL", "a folder", "exists")
SUFFIX = {"file": ".json", "image": ".png", "plot": ".png", "folder": ""}
NAMES = st.text(st.characters(whitelist_categories=("Ll", "Lu", "Nd"), whitelist_characters="-_ é"),
                min_size=1, max_size=12).filter(lambda name: name.strip(" ") == name)


@pytest.fixture(scope="module")
def inputs(tiny_dataset, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("inputs")
    shutil.copy(tiny_dataset, folder / "d.h5")
    (folder / "m.pt").write_bytes(b"a checkpoint the user keeps")
    return folder


def bad_path(case: str, work: Path, what: str, name: str, inputs: tuple[str, ...]) -> str | None:
    """The path of ``case`` for an output of kind ``what``, or None where the case does not apply."""
    file_name = name + SUFFIX[what]
    if case == "the input":
        return str(work / inputs[0]) if inputs else None
    if case == "under a file":
        return str(work / "plain" / file_name)
    if case == "read-only folder":
        return str(work / "ro" / file_name)
    if case in ("empty", "blank", "NUL"):
        return {"empty": "", "blank": "  ", "NUL": str(work / f"{name}\x00{SUFFIX[what]}")}[case]
    if case == "a folder":
        return None if what == "folder" else str(work / "figures")
    return str(work / "kept.h5")  # exists


@settings(max_examples=examples(60))
@given(command=st.sampled_from(sorted(COMMANDS)), choice=st.data(), case=st.sampled_from(CASES), name=NAMES)
def test_a_bad_output_path_is_one_line_and_changes_nothing(inputs, command, choice, case, name):
    args, outputs, reads = COMMANDS[command]
    flag = choice.draw(st.sampled_from(sorted(outputs)))
    if case == "exists" and command not in OVERWRITE:
        case = "a folder"  # the others replace an existing file, as documented, or reuse a run folder
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        for source in inputs.iterdir():
            shutil.copy(source, work / source.name)
        (work / "plain").write_text("x")
        (work / "ro").mkdir()
        (work / "figures").mkdir()
        (work / "kept.h5").write_bytes(b"a file the user keeps")
        path = bad_path(case, work, outputs[flag], name, reads)
        if path is None:
            return
        event(f"{command} {flag} {case}")
        real_access = os.access  # root writes anywhere: the check is made to answer as for a user
        locked = work / "ro"
        before = snapshot(work)
        cwd = os.getcwd()
        os.chdir(work)
        try:
            with pytest.MonkeyPatch.context() as patch:
                patch.setattr(os, "access", lambda p, mode: Path(p) != locked and real_access(p, mode))
                line_args = [command, *(str(work / a) if a in reads else a for a in args), flag, path]
                one_line(runner.invoke(app, line_args), flag)
        finally:
            os.chdir(cwd)
        assert snapshot(work) == before
        assert sorted(p.name for p in work.iterdir()) == sorted(["plain", "ro", "figures", "kept.h5", *(
            source.name for source in inputs.iterdir())])
