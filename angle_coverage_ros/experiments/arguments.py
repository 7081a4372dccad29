"""The command lines (the simulator's, the launcher's, the benchmarks'): a bad option is
refused before any work, with exit code 2 and one line naming the option and what it takes
(argparse alone prints its usage block, and a bad case file or output folder would end in a
traceback)."""
from __future__ import annotations

import argparse
import math
from typing import NoReturn
from pathlib import Path

from angle_coverage_ros.core.model import check_mission
from angle_coverage_ros.core.parameters import (MissionParameters, ParameterError,
                                                load_parameters)


class OneLineParser(argparse.ArgumentParser):
    """argparse with its errors on one line: "prog: argument --x: what is wrong"."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message}\n")

    def parse_args(self, args=None, namespace=None):
        """As argparse, but a value that starts with '-' and is no option (--lose-drone -1@1)
        is the value it follows, as --lose-drone=-1@1 is, and so checked for what it says
        (argparse would say the option "expected one argument")."""
        import sys
        args = list(sys.argv[1:] if args is None else args)
        known = {s for a in self._actions for s in a.option_strings}
        takes_one = {s for a in self._actions if a.option_strings and a.nargs is None
                     for s in a.option_strings}
        joined, k = [], 0
        while k < len(args):
            if (args[k] in takes_one and k + 1 < len(args) and args[k + 1].startswith("-")
                    and not args[k + 1].startswith("--") and args[k + 1] not in known):
                joined.append(f"{args[k]}={args[k + 1]}")
                k += 2
                continue
            joined.append(args[k])
            k += 1
        return super().parse_args(joined, namespace)

    def refuse(self, option: str, value, why: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {option} {value}: {why}\n")

    def case(self, option: str, path, fits: bool = True) -> MissionParameters:
        """The parameters of a case file (whose mission fits in memory, with fits: False when
        the command flies another duration and checks that), or the file's problem on one
        line."""
        try:
            p = load_parameters(path)
            if fits:
                check_mission(p)
            return p
        except ParameterError as e:     # the file itself: its reason; else the key's
            self.refuse(option, path, e.allowed if e.name == "config" else str(e))

    def flown_for(self, option: str, p: MissionParameters, duration: float) -> MissionParameters:
        """p flown for `duration` (a whole number of control steps that fits in memory), or the
        option's problem on one line."""
        try:
            flown = p.replace(duration=duration)
            check_mission(flown)
            return flown
        except ParameterError as e:
            self.refuse(option, f"{duration:g}", f"{e.allowed} ({e.name})")

    def folder(self, option: str, path) -> Path:
        """An output folder, made if need be, written to and held for this process as the
        simulator's is (analysis/record.claim_output_folder), before any work."""
        from angle_coverage_ros.analysis.record import OutputFolderError, claim_output_folder
        if not str(path).strip():
            self.refuse(option, repr(str(path)), "must name a folder (. for this one)")
        path = Path(path)
        try:
            claim_output_folder(path)
        except OutputFolderError as e:
            self.refuse(option, path, str(e))
        return path


def summary_of(doc: str) -> str:
    """A module docstring's first paragraph on one line (its first line may stop mid-sentence),
    for --help."""
    return " ".join(doc.strip().split("\n\n")[0].split())


def options_text(options: dict) -> str:
    """Command-line options as a user typed them: {"dt": 0.07} -> "--dt 0.07"."""
    return " ".join(f"--{name} {value:g}" if isinstance(value, float) else f"--{name} {value}"
                    for name, value in options.items())


def folder_path(text: str) -> Path:
    """An argparse type: a folder's path, not empty (Path('') is the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: must name a folder (. for this one)")
    return Path(text)


def whole(minimum: int):
    """An argparse type: a whole number >= minimum."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: must be a whole number >= {minimum}")
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{text!r}: must be >= {minimum}")
        return value
    return parse


def seconds(text: str) -> float:
    """An argparse type: a finite time > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a time in s")
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite time > 0 s")
    return value
