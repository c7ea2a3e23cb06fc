"""The uArm serial client on a bad line: scenario x dialect -> moves completed / sent, wrong positions, call times,
connect time and board resets, against the serial emulator (the twin behind a pseudo-terminal).

A wrong position is a pose the client reported (the return of `move_to`) more than `--wrong-mm` from the twin's
true tool tip at that moment. A move counts as completed when `move_to` returned and the arm is within
`--arrived-mm` of the target. Call time is compared with the move's own time (distance / speed, in wall
seconds). The emulator runs its physics `--time-scale` times faster than real time (moves are shorter in wall
time; the line, the firmware's timing and the client are unchanged); pass 1 for real time.

Prints a table to stderr and one JSON object to stdout.
Usage: MUJOCO_GL=egl python benchmarks/bench_serial.py [--moves 100] [--dialects 3.x,4.x] [--scenarios clean,mixed]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from sim_twin import TwinConfig, UArmTwin  # noqa: E402
from sim_twin.serial_emulator import UArmSerialEmulator  # noqa: E402
from sim_twin.serial_faults import FaultConfig  # noqa: E402
from uarm.backend import ArmError, ArmRefused  # noqa: E402
from uarm.kinematics import UnreachableError, check_reachable  # noqa: E402
from uarm.serial_client import SerialArmBackend  # noqa: E402

SCENARIOS: dict[str, FaultConfig] = {
    "clean": FaultConfig(),
    "lost-5%": FaultConfig(drop_rate=0.05),
    "garbled-10%": FaultConfig(garble_rate=0.10),  # truncation, changed digits, junk bytes, debug noise
    "unanswered-5%": FaultConfig(command_loss_rate=0.025, no_reply_rate=0.025),  # half before, half after
    "duplicated-10%": FaultConfig(duplicate_rate=0.10),
    "truncated-15%": FaultConfig(garble_rate=0.15, garble_kinds=("truncate",)),  # the wrong-position line
    "mixed": FaultConfig(
        drop_rate=0.03,
        garble_rate=0.05,
        duplicate_rate=0.05,
        command_loss_rate=0.02,
        no_reply_rate=0.02,
        burst_rate=0.005,
        burst_lines=4,
    ),
}
HOME_MM = np.array([200.0, 0.0, 150.0])
BOX_MM = (np.array([160.0, -80.0, 70.0]), np.array([260.0, 80.0, 150.0]))  # free space above the cube


@dataclass
class Move:
    target: np.ndarray
    speed: float
    own_time_s: float


def plan_moves(count: int, dialect: str, seed: int, speed: float) -> list[Move]:
    """Random reachable targets, each 20-50 mm from the one before (bounded steps, as the learner sends)."""
    rng = np.random.default_rng(seed)
    moves, here = [], HOME_MM.copy()
    while len(moves) < count:
        step = rng.normal(size=3)
        step *= rng.uniform(20.0, 50.0) / np.linalg.norm(step)
        target = np.round(here + step, 2)
        if np.any(target < BOX_MM[0]) or np.any(target > BOX_MM[1]):
            continue
        try:
            check_reachable(target, dialect)
        except UnreachableError:
            continue
        moves.append(Move(target, speed, float(np.linalg.norm(target - here)) / speed))
        here = target
    return moves


def run(dialect: str, scenario: str, moves: list[Move], args: argparse.Namespace) -> dict[str, object]:
    twin = UArmTwin(TwinConfig(firmware=dialect, fast_render=True), seed=args.seed)
    emulator = UArmSerialEmulator(
        twin=twin,
        dialect=dialect,
        faults=SCENARIOS[scenario],
        seed=args.seed,
        boot_delay_s=args.boot_delay,
        time_scale=args.time_scale,
    ).start()
    backend = SerialArmBackend(emulator.device_path)
    result: dict[str, object] = {"dialect": dialect, "scenario": scenario, "sent": len(moves)}
    try:
        started = time.monotonic()
        try:
            backend.connect()
            result["connect_s"] = round(time.monotonic() - started, 3)
        except ArmError as exc:
            result.update(connect_s=None, connect_error=str(exc))
            return result
        completed = wrong = refused = failed = 0
        worst_wrong_mm, call_s, excess_s, errors = 0.0, [], [], []
        for move in moves:
            started = time.monotonic()
            try:
                reported = backend.move_to(move.target, move.speed)
            except ArmRefused as exc:
                refused += 1
                errors.append(str(exc))
                continue
            except ArmError as exc:
                failed += 1
                errors.append(str(exc))
                continue
            finally:
                elapsed = time.monotonic() - started
                call_s.append(elapsed)
                excess_s.append(elapsed - move.own_time_s / args.time_scale)
            with emulator._twin_lock:  # the emulator thread steps the twin
                true_tip = twin.position_mm().copy()
            error_mm = float(np.linalg.norm(reported - true_tip))
            worst_wrong_mm = max(worst_wrong_mm, error_mm)
            if error_mm > args.wrong_mm:
                wrong += 1
                errors.append(f"wrong position: reported {reported.round(2)}, true {true_tip.round(2)}")
            if float(np.linalg.norm(true_tip - move.target)) <= args.arrived_mm:
                completed += 1
        health = backend.health()
        result.update(
            completed=completed,
            completed_share=round(completed / len(moves), 3),
            failed=failed,
            refused=refused,
            wrong_positions=wrong,
            worst_report_error_mm=round(worst_wrong_mm, 3),
            p50_call_s=round(float(np.percentile(call_s, 50)), 3),
            p99_call_s=round(float(np.percentile(call_s, 99)), 3),
            max_excess_over_own_time_s=round(float(np.max(excess_s)), 3),
            board_boots=emulator.boots,  # the first open's DTR reset included
            board_resets_after_connect=int(health["board_resets"]),
            port_opens=1 + int(health["reconnects"]),
            client=dict(
                (key, int(health[key]))
                for key in (
                    "retries",
                    "timeouts",
                    "garbled_lines",
                    "duplicate_replies",
                    "duplicate_lines",
                    "late_replies",
                    "disagreeing_readings",
                    "lost_moves_resent",
                    "moves_confirmed_by_polling",
                )
            ),
            injected={key: value for key, value in emulator.faults.counts.items() if value},
            first_errors=errors[:3],
        )
        return result
    finally:
        backend.close()
        emulator.stop()
        twin.close()


def table(results: list[dict[str, object]]) -> str:
    header = "| scenario | dialect | completed | wrong | p99 call s | max over own s | connect s | boots | opens |"
    lines = [header, "|" + "---|" * 9]
    for r in results:
        lines.append(
            f"| {r['scenario']} | {r['dialect']} | {r.get('completed', 0)}/{r['sent']}"
            f" | {r.get('wrong_positions', '-')}"
            f" | {r.get('p99_call_s', '-')} | {r.get('max_excess_over_own_time_s', '-')} | {r.get('connect_s')}"
            f" | {r.get('board_boots', '-')} | {r.get('port_opens', '-')} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=100)
    parser.add_argument("--dialects", default="3.x,4.x")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--speed", type=float, default=150.0, help="mm/s of every move")
    parser.add_argument("--time-scale", type=float, default=3.0, help="emulated physics speed-up (1 = real time)")
    parser.add_argument("--boot-delay", type=float, default=0.3, help="s the emulated board boots after a reset")
    parser.add_argument("--wrong-mm", type=float, default=1.0, help="report error that counts as a wrong position")
    parser.add_argument("--arrived-mm", type=float, default=1.0, help="distance to the target that counts as arrived")
    args = parser.parse_args()
    dialects = args.dialects.split(",")
    scenarios = args.scenarios.split(",")
    for name in scenarios:
        if name not in SCENARIOS:
            parser.error(f"--scenarios: unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    for dialect in dialects:
        if dialect not in ("3.x", "4.x"):
            parser.error(f"--dialects: unknown dialect {dialect!r}; choose 3.x and/or 4.x")
    started = time.monotonic()
    results = []
    for dialect in dialects:
        moves = plan_moves(args.moves, dialect, args.seed, args.speed)
        for scenario in scenarios:
            results.append(run(dialect, scenario, moves, args))
            print(table(results[-1:]).splitlines()[-1], file=sys.stderr, flush=True)
    print(table(results), file=sys.stderr)
    summary = {
        "moves_per_run": args.moves,
        "time_scale": args.time_scale,
        "wrong_mm": args.wrong_mm,
        "wall_s": round(time.monotonic() - started, 1),
        "results": results,
    }
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
