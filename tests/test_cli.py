"""The ``sslrl`` command line as a newcomer meets it: every subcommand's ``--help`` exits 0, and bad input is one
line naming the option, exit 2, without a usage block. All in this process (``sslrl.cli.main``): parsing is cheap,
a subprocess per case would cost seconds each."""

from __future__ import annotations

import argparse
import re
import shlex
from pathlib import Path

import pytest

from sslrl.cli import build_parser, main

PASSTHROUGH_HELP = [["calibrate", "board"], ["calibrate", "intrinsics"], ["calibrate", "--twin"], ["target", "tune"],
                    ["twin-serial"]]
"""Subcommands that hand their arguments to a routine's own parser."""


def subcommands(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> list[list[str]]:
    """Every (nested) subcommand of ``parser``, as the words that name it."""
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.append([*prefix, name])
                out += subcommands(sub, (*prefix, name))
    return out


ALL = subcommands(build_parser())


def run(capsys, argv: list[str]) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's --help and errors
        code = exc.code if isinstance(exc.code, int) else 1
    out = capsys.readouterr()
    return code, out.out, out.err


def test_the_subcommands_are_found():
    names = {" ".join(c) for c in ALL}
    assert {"train", "bench", "report", "search", "up", "doctor", "calibrate", "target", "jog", "pretrain encoder",
            "analysis", "bag"} <= names, names


@pytest.mark.parametrize("words", ALL + PASSTHROUGH_HELP, ids=" ".join)
def test_every_subcommand_help_exits_0(capsys, words):
    code, out, err = run(capsys, [*words, "--help"])
    assert code == 0, err
    assert "usage:" in out or words[0] in ("calibrate", "target") and out.strip(), out


BAD_INPUTS = [
    (["train", "--out", "RUN", "--steps", "abc"], "argument --steps: invalid int value: 'abc'"),
    (["train", "--out", "RUN", "--fault-backoff-s", "abc"], "argument --fault-backoff-s: invalid float value"),
    (["train", "--out", "RUN", "--threads", "0"], "num_threads (--threads) must be >= 1, got 0"),
    (["train", "--out", "RUN", "--checkpoint-every-s", "-1"], "checkpoint_every_s (--checkpoint-every-s) must be"),
    (["train", "--steps", "5"], "the following arguments are required: --out"),
    (["train", "--out", "RUN", "--bogus"], "sslrl train: error: unrecognized arguments: --bogus"),
    (["train", "--out", "RUN", "--mode", "fast"], "argument --mode: invalid choice: 'fast'"),
    (["train", "--out", "RUN", "--set", "hidden_dim"], "override 'hidden_dim' is not KEY=VALUE"),
    (["bench", "--workers", "abc"], "argument --workers: invalid int value: 'abc'"),
    (["pretrain", "encoder", "--bag", "B", "--agent", "curl", "--out", "F"], "required: --updates"),
    (["pretrain", "nothing"], "argument pretrain_command: invalid choice: 'nothing'"),
    (["jog", "z", "abc"], "argument mm: invalid float value: 'abc'"),
    (["jog", "q", "5"], "argument axis: invalid choice: 'q'"),
    (["up", "nosuchstack"], "unknown stack 'nosuchstack'"),
    (["view", "--image-rate", "abc"], "argument --image-rate: invalid float value: 'abc'"),
    (["doctor", "--twin", "--latency", "--latency-at", "a,b,c"], "--latency-at must be X,Y,Z in mm"),
    (["calibrate", "--twin", "--grid", "axb"], "--grid wants STRETCHxANGLE counts"),
    (["calibrate", "intrinsics", "--views", "abc"], "argument --views: invalid int value: 'abc'"),
    (["calibrate"], "use --twin to calibrate the twin here"),
    (["target", "tune", "--image", "x.png", "--box", "a,b,c,d"], "--box wants X,Y,WIDTH,HEIGHT"),
    (["target"], "usage: sslrl target tune"),
    (["twin-serial", "--bogus"], "unrecognized arguments: --bogus"),
    (["status", "--bogus"], "sslrl status: error: unrecognized arguments: --bogus"),
    (["nosuchcommand"], "argument command: invalid choice: 'nosuchcommand'"),
]


@pytest.mark.parametrize("argv, message", BAD_INPUTS, ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_bad_input_is_one_line_naming_the_cause_and_exit_2(tmp_path, capsys, argv, message):
    argv = [str(tmp_path / "run") if a == "RUN" else a for a in argv]
    code, _, err = run(capsys, argv)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert message in lines[0] and "usage:" not in lines[0].split(message)[0], lines[0]
    assert not (tmp_path / "run").exists()


def test_progress_off_a_terminal_is_a_line_every_log_every_steps_and_a_summary_ends_the_run(tmp_path, capsys):
    from tests.core.test_checkpoint_faults import EP, TINY

    out = tmp_path / "run"
    argv = [a for a in TINY if a != "--quiet"]
    assert main(["train", *argv, "--steps", str(2 * EP), "--log-every", "50", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "\r" not in err
    steps = [int(line.split()[1].split("/")[0]) for line in err.splitlines() if line.startswith("step ")]
    assert steps == [56, 104, 152, 200], err  # the first step at or past each multiple of 50 (8 env steps a step)
    assert "steps/s, ETA " in err and "last return " in err
    assert "done in " in err and f"{2 * EP} env steps, 2 episodes" in err
    assert "evaluation: final " in err and f"at step {2 * EP}" in err
    assert f"TensorBoard: {out / 'tb'} (open with: tensorboard --logdir {out / 'tb'})" in err
    assert f"checkpoint: {out / 'ckpt'}" in err


# --- the README's commands parse ----------------------------------------------------------------------------
README = Path(__file__).resolve().parents[1] / "README.md"


def readme_commands() -> list[tuple[int, str]]:
    """(line, text after `sslrl`) of every `sslrl ...` command in the README's shell code blocks."""
    found, block, pending = [], None, ""
    for number, line in enumerate(README.read_text().splitlines(), 1):
        if line.startswith("```"):
            block = line[3:].strip() if block is None else None
            continue
        if block not in ("bash", "sh", ""):
            continue
        line = pending + line.strip()
        if line.endswith("\\"):
            pending = line[:-1] + " "
            continue
        pending = ""
        match = re.match(r"(?:\S*/)?sslrl\s+(.*)", line)
        if match:
            found.append((number, re.sub(r"\s+#.*$", "", match.group(1))))
    return found


def variants(text: str) -> list[str]:
    """A synopsis as commands: without its optional ``[...]`` parts, and with each alternative of them."""
    groups = re.findall(r"\[([^\[\]]*)\]", text)
    bare = re.sub(r"\s*\[[^\[\]]*\]", "", text)
    if not groups:
        return [bare]
    widest = max(len(g.split(" | ")) for g in groups)
    full = [re.sub(r"\[([^\[\]]*)\]", lambda m, i=i: m.group(1).split(" | ")[min(i, m.group(1).count(" | "))],
                   text) for i in range(widest)]
    return [bare, *full]


def parse_like_sslrl(argv: list[str]) -> None:
    """Parse as ``sslrl`` would, including the routine's own parser behind a passthrough subcommand."""
    from calibration.cli import build_parser as calibrate_parser
    from calibration.intrinsics_cli import board_parser, intrinsics_parser
    from calibration.tune import tune_parser
    from sim_twin.serial_emulator import build_arg_parser as emulator_parser
    from sslrl.recording.pretrain_cli import _train_args

    args, extra = build_parser().parse_known_args(argv)
    if args.command == "calibrate" and extra and extra[0] in ("board", "intrinsics"):
        (board_parser if extra[0] == "board" else intrinsics_parser)().parse_args(extra[1:])
    elif args.command == "calibrate":
        calibrate_parser().parse_args(extra)
    elif args.command == "target":
        assert extra[:1] == ["tune"], argv
        tune_parser().parse_args(extra[1:])
    elif args.command == "twin-serial":
        emulator_parser().parse_args(extra)
    elif args.command == "pretrain" and args.pretrain_command == "run":
        _train_args(extra)
    else:
        assert not extra, f"unrecognized arguments: {extra}"


COMMANDS = readme_commands()


def test_the_readme_has_its_commands():
    assert len(COMMANDS) >= 30 and {c.split()[0] for _, c in COMMANDS} >= {"train", "up", "doctor", "bench"}


@pytest.mark.parametrize("line, command", COMMANDS, ids=[f"README:{n}" for n, _ in COMMANDS])
def test_every_readme_command_parses(line, command, capsys):
    for text in variants(command):
        argv = [w for w in shlex.split(text) if w != "..."]
        argv = [w[:-3] if w.endswith("...") else w for w in argv]
        try:
            parse_like_sslrl(argv)
        except SystemExit:
            raise AssertionError(f"README.md:{line}: `sslrl {text}`: {capsys.readouterr().err.strip()}") from None
