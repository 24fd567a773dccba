"""Fuzz the ground station's inputs: classes of seeded cases, each case's outcome counted.

A case class (:class:`CaseClass`) yields seeded cases and runs one; :data:`CLASSES` lists them.
The file classes here mutate the shipped missions (``missions/*.mission``, through what
``drca-gcs check`` runs) and configs (``config/*.toml`` plus :data:`BAD_CONFIGS`, through
``load_settings``, what ``run``/``preflight`` run first). Outcomes: ``accepted``; ``rejected``
(a GcsError, one line starting with the file's path); ``bad_message`` (a GcsError of another
shape); ``traceback`` (any other exception); ``slow`` (over LIMIT_S of CPU); ``memory`` (the
process's peak RSS rose more than LIMIT_MB above its resident size before the case). Every
class writes its own section.

    .venv/bin/python bench/fuzz.py [--write BENCHMARKS.md] [--classes mission,config]
                                   [--cases N] [--seed S]

tests/unit/test_input_fuzz.py runs the same classes with fewer cases.
"""

from __future__ import annotations

import argparse
import random
import resource
import sys
import tempfile
import time
from abc import ABC, abstractmethod
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.report import write_section
from gcs.errors import GcsError

ROOT = Path(__file__).resolve().parent.parent
LIMIT_S = 1.0
"""CPU seconds one case may take."""
LIMIT_MB = 200.0
"""Peak resident memory the process may reach while running a case [MB]."""
OUTCOMES = ("accepted", "rejected", "bad_message", "traceback", "slow", "memory")


@dataclass(frozen=True, slots=True)
class Case:
    """One input: ``kind`` names how it was made (a mutation), ``data`` is what is fed in."""

    kind: str
    data: bytes


@dataclass(frozen=True, slots=True)
class Result:
    case: Case
    outcome: str
    """One of OUTCOMES (``slow`` and ``memory`` win over the others)."""
    message: str
    cpu_s: float
    wall_s: float


def peak_rss_mb() -> float:
    """This process's peak resident set size so far [MB] (Linux: ru_maxrss is in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def rss_mb() -> float:
    """This process's resident set size now [MB] (/proc/self/statm)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def over_memory(rss_before_mb: float, peak_before_mb: float) -> bool:
    """Whether a case took more than LIMIT_MB above what the process held before it: the peak
    rose during the case and now stands that far above the resident size at its start (a test
    process that is already large for other reasons is not held against the case)."""
    peak = peak_rss_mb()
    return peak > peak_before_mb and peak - rss_before_mb > LIMIT_MB


class CaseClass(ABC):
    """A class of fuzz cases. Subclasses: a name, seeded cases, and how to run one.

    ``workdir`` is a scratch directory the class may write into (it outlives the instance).
    """

    name: str
    """Section ``fuzz_<name>`` of BENCHMARKS.md; ``--classes`` selects by it."""
    default_cases: int
    description: str

    def __init__(self, workdir: Path) -> None:
        self.workdir = workdir

    @abstractmethod
    def cases(self, n: int, seed: int) -> Iterator[Case]:
        """``n`` cases, the same for the same seed."""

    @abstractmethod
    def run(self, case: Case) -> Result:
        """Feed ``case`` in and classify what happened (never raises)."""


class FileCaseClass(CaseClass):
    """Cases that are files, checked in-process by ``check(path)`` (raises GcsError to reject)."""

    suffix: str

    def __init__(self, workdir: Path) -> None:
        super().__init__(workdir)
        self.path = workdir / f"case{self.suffix}"

    @abstractmethod
    def check(self, path: Path) -> None:
        """What the CLI runs on such a file; returns if accepted."""

    @abstractmethod
    def cli_args(self, path: Path) -> list[str]:
        """``drca-gcs`` arguments that read ``path`` and stop at its first error."""

    def run(self, case: Case) -> Result:
        self.path.write_bytes(case.data)
        return timed(case, self._classify)

    def _classify(self) -> tuple[str, str]:
        try:
            self.check(self.path)
            return "accepted", ""
        except GcsError as exc:
            message = str(exc)
            one_line = "\n" not in message and message.startswith(f"{self.path}:")
            return ("rejected" if one_line else "bad_message"), message
        except Exception as exc:  # the point is to count them
            return "traceback", f"{type(exc).__name__}: {exc}"[:300]


def timed(case: Case, classify: Callable[[], tuple[str, str]]) -> Result:
    """Run ``classify() -> (outcome, message)`` for one case under the CPU and memory limits
    (``slow`` and ``memory`` win over its outcome)."""
    rss0, peak0 = rss_mb(), peak_rss_mb()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    outcome, message = classify()
    cpu_s, wall_s = time.process_time() - cpu0, time.perf_counter() - wall0
    if over_memory(rss0, peak0):
        outcome = "memory"
    elif cpu_s > LIMIT_S:
        outcome = "slow"
    return Result(case, outcome, message, cpu_s, wall_s)


# -- byte-level mutations, shared by the file classes -------------------------------------------
Mutator = Callable[[random.Random, bytes, list[bytes]], bytes]
UNICODE_DIGITS = "０１２３４５６７８９٠١٢٣٤٥٦٧٨٩۰۱۲۳۴۵۶۷۸۹०१२३४५६७८९"


def _span(rng: random.Random, data: bytes, most: int = 64) -> tuple[int, int]:
    start = rng.randrange(len(data) + 1)
    return start, min(len(data), start + rng.randint(1, most))


def flip(rng: random.Random, data: bytes, _: list[bytes]) -> bytes:
    out = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        if out:
            out[rng.randrange(len(out))] ^= 1 << rng.randrange(8)
    return bytes(out)


def delete(rng: random.Random, data: bytes, _: list[bytes]) -> bytes:
    a, b = _span(rng, data)
    return data[:a] + data[b:]


def duplicate(rng: random.Random, data: bytes, _: list[bytes]) -> bytes:
    a, b = _span(rng, data, 200)
    return data[:b] + data[a:b] * rng.choice((1, 2, 10, 1000)) + data[b:]


def truncate(rng: random.Random, data: bytes, _: list[bytes]) -> bytes:
    return data[:rng.randrange(len(data) + 1)]


def splice(rng: random.Random, data: bytes, corpus: list[bytes]) -> bytes:
    other = rng.choice(corpus)
    return data[:rng.randrange(len(data) + 1)] + other[rng.randrange(len(other) + 1):]


def insert(rng: random.Random, data: bytes, _: list[bytes], pieces: tuple[bytes, ...]) -> bytes:
    at = rng.randrange(len(data) + 1)
    return data[:at] + rng.choice(pieces) + data[at:]


def unicode_digits(rng: random.Random, data: bytes, _: list[bytes]) -> bytes:
    text = data.decode("utf-8", "replace")
    spots = [i for i, ch in enumerate(text) if ch in "0123456789"]
    chars = list(text)
    for i in rng.sample(spots, min(len(spots), rng.randint(1, 3))):
        chars[i] = rng.choice(UNICODE_DIGITS)
    return "".join(chars).encode()


def huge_number(rng: random.Random, data: bytes, _: list[bytes]) -> bytes:
    text = data.decode("utf-8", "replace")
    spots = [i for i, ch in enumerate(text) if ch in "0123456789"]
    if not spots:
        return data
    i = rng.choice(spots)
    big = rng.choice(("1e309", "9" * rng.choice((20, 400, 5000)), "1e-400", "0.0",
                      "-1e308", "4294967297", "1" + "0" * 300))
    return (text[:i] + big + text[i + 1:]).encode()


def nest(rng: random.Random, data: bytes, _: list[bytes], open_close: tuple[bytes, bytes],
         inner: bytes) -> bytes:
    depth = rng.choice((10, 60, 65, 200, 500, 3000))
    at = rng.randrange(len(data) + 1)
    return data[:at] + open_close[0] * depth + inner + open_close[1] * depth + data[at:]


def mutate(rng: random.Random, data: bytes, corpus: list[bytes],
           mutators: dict[str, Mutator]) -> Case:
    """1 to 3 mutations of ``data``; the case kind is the first one's name."""
    names = [rng.choice(list(mutators)) for _ in range(rng.choice((1, 1, 1, 2, 3)))]
    for name in names:
        data = mutators[name](rng, data, corpus)
    return Case(names[0], data)


COMMON: dict[str, Mutator] = {
    "flip": flip, "delete": delete, "duplicate": duplicate, "truncate": truncate,
    "splice": splice, "unicode_digits": unicode_digits, "huge_number": huge_number,
}


# -- missions -----------------------------------------------------------------------------------
_MISSION_PIECES = tuple(p.encode() for p in (
    "{", "}", "(", ")", ";", ",", "=>", "..", "$", '"', "\\", "#", "\n", "\0", "\r", "\t",
    "vehicle 9, start => (0, 0);", "param d_sep_m => 50;", "land 1;", "takeoff 2, alt => 1;",
    "goto 1, (0, 0), speed => 1;", "while (1) { sleep 0; }", "for my $i (1..1e9) { }",
    "repeat 99999 { repeat 99999 { sleep 1; } }", "sqrt(-1)", "1/0", "$undefined",
    'param turn => "' + "x" * 2000 + '";', "\u00e9", "\U0001f680", "\ufeff", "\u202e",
))
MISSION_MUTATORS: dict[str, Mutator] = {
    **COMMON,
    "insert": lambda rng, d, c: insert(rng, d, c, _MISSION_PIECES),
    "nest_parens": lambda rng, d, c: nest(rng, d, c, (b"(", b")"), b"1"),
    "nest_blocks": lambda rng, d, c: nest(rng, d, c, (b"repeat 1 {", b"}"), b"sleep 0;"),
    "nest_signs": lambda rng, d, c: nest(rng, d, c, (b"-", b""), b"1"),
}


class MissionFuzz(FileCaseClass):
    name = "mission"
    suffix = ".mission"
    default_cases = 50_000
    description = ("mutations of the shipped missions, checked as `drca-gcs check FILE` does "
                   "(`gcs.commands.common.load_checked`: parse, elaborate, parameters, pads)")

    def __init__(self, workdir: Path) -> None:
        super().__init__(workdir)
        self.corpus = [p.read_bytes() for p in sorted((ROOT / "missions").glob("*.mission"))]

    def cases(self, n: int, seed: int) -> Iterator[Case]:
        rng = random.Random(seed)
        head = self.corpus[0]
        fixed = [
            Case("big_one_line", head.replace(b"\n", b" ") + b" sleep 1;" * 1_200_000),  # 10 MB
            Case("max_tokens", b"vehicle 1, start => (0, 0);\nsleep " + b"1," * 60_000 + b"1;"),
            Case("statements", b"vehicle 1, start => (0, 0);\n" + b"sleep 0;\n" * 12_000),
            Case("evaluations", b"vehicle 1, start => (0, 0);\nfor my $i (1..40000) { sleep "
                 + b"+".join([b"1"] * 30) + b"; }\n"),
            Case("unicode_start", "vehicle １, start => (-٧.۵, -１۰);\n".encode()),
            Case("pads", b"vehicle 1, start => (0, 0);\nvehicle 2, start => (0.5, 0);\n"),
        ]
        yield from fixed[:n]
        for _ in range(n - len(fixed)):
            yield mutate(rng, rng.choice(self.corpus), self.corpus, MISSION_MUTATORS)

    def check(self, path: Path) -> None:
        from gcs.commands.common import load_checked

        load_checked(path, [])

    def cli_args(self, path: Path) -> list[str]:
        return ["check", str(path)]


# -- configs ------------------------------------------------------------------------------------
_V = '[[vehicle]]\nsystem_id = 1\nendpoint = "udpout:127.0.0.1:18570"\n'
_V2 = '[[vehicle]]\nsystem_id = 2\nendpoint = "udpout:127.0.0.1:18571"\n'
_BAD_CONFIG_ERRORS = {
    "non_utf8": "not UTF-8",
    "endpoint_int": "vehicle[1].endpoint: must be a string",
    "rotation_str": "mocap.rotation: must be an array",
    "rotation_nan": "mocap.rotation[1][1]: must be a finite",
    "offset_inf": "mocap.offset_m[1]: must be a finite",
    "link_timeout_nan": "gcs.link_timeout_s: must be a finite",
    "mocap_timeout_inf": "mocap.timeout_s: must be a finite",
    "zenoh_timeout_nan": "zenoh.connect_timeout_s: must be a finite",
    "margin_inf": "geofence.margin_m: must be a finite",
    "listen_port": "mocap.listen: expected HOST:PORT",
    "zenoh_connect_str": "zenoh.connect: must be an array",
    "zenoh_enabled_str": "zenoh.enabled: must be true or false",
    "rate_hz_1e9": "gcs.rate_hz: must be > 0 and <= 1000",
    "realtime_priority_float": "gcs.realtime_priority: must be an integer",
    "system_id_bool": "vehicle[1].system_id: must be an integer, got true",
    "system_id_float": "vehicle[1].system_id: must be an integer, got 1.0",
    "mocap_id_negative": "vehicle[2].mocap_id: must be 1..65535, got -1",
    "mocap_id_70000": "vehicle[2].mocap_id: must be 1..65535, got 70000",
    "mocap_id_duplicate": "vehicle[2].mocap_id: mocap body 1 is also vehicle[1]'s",
    "system_id_duplicate": "vehicle[2].system_id: 1 is also vehicle[1]'s",
    "log_dir_under_a_file": "gcs.log_dir:",
    "deep_arrays": "nested too deep",
    "int_5000_digits": "invalid TOML",
    "gcs_not_a_table": "gcs: must be a table",
    "vehicle_not_an_array": "vehicle: must be an array of tables",
    "endpoint_missing": "vehicle[1].endpoint: required",
    "endpoint_unicode_port": "vehicle[1].endpoint: expected",
    "zenoh_endpoint_typo": "zenoh.connect[1]: expected PROTOCOL/ADDRESS",
    "drca_bool": "drca.eps_m_s: must be a number, got true",
    "mocap_options_int": "mocap.options.rate: must be a string",
    "gcs_system_id_true": "gcs.system_id: must be an integer, got true",
    "log_dir_name_too_long": "gcs.log_dir: File name too long",
    "offset_int_beyond_float": "mocap.offset_m[1]: must be a finite number, got inf",
}
_BAD_CONFIG_TEXTS: dict[str, str | bytes] = {
    "non_utf8": b"[gcs]\nsystem_id = 250\n# \xff\xfe\n" + _V.encode(),
    "endpoint_int": "[[vehicle]]\nsystem_id = 1\nendpoint = 1\n",
    "rotation_str": '[mocap]\nrotation = "x"\n' + _V,
    "rotation_nan": "[mocap]\nrotation = [[nan, 1, 0], [1, 0, 0], [0, 0, -1]]\n" + _V,
    "offset_inf": "[mocap]\noffset_m = [inf, 0, 0]\n" + _V,
    "link_timeout_nan": "[gcs]\nlink_timeout_s = nan\n" + _V,
    "mocap_timeout_inf": "[mocap]\ntimeout_s = inf\n" + _V,
    "zenoh_timeout_nan": "[zenoh]\nconnect_timeout_s = nan\n" + _V,
    "margin_inf": "[geofence]\nnorth_min_m = -9.0\nnorth_max_m = 9.0\neast_min_m = -9.0\n"
                  "east_max_m = 9.0\nmargin_m = inf\n" + _V,
    "listen_port": '[mocap]\nlisten = "h:99999"\n' + _V,
    "zenoh_connect_str": '[zenoh]\nconnect = "tcp/router:7447"\n' + _V,
    "zenoh_enabled_str": '[zenoh]\nenabled = "yes"\n' + _V,
    "rate_hz_1e9": "[gcs]\nrate_hz = 1e9\n" + _V,
    "realtime_priority_float": "[gcs]\nrealtime_priority = 1.5\n" + _V,
    "system_id_bool": '[[vehicle]]\nsystem_id = true\nendpoint = "udpout:127.0.0.1:1"\n',
    "system_id_float": '[[vehicle]]\nsystem_id = 1.0\nendpoint = "udpout:127.0.0.1:1"\n',
    "mocap_id_negative": _V + _V2 + "mocap_id = -1\n",
    "mocap_id_70000": _V + _V2 + "mocap_id = 70000\n",
    "mocap_id_duplicate": _V + _V2 + "mocap_id = 1\n",
    "system_id_duplicate": _V + _V,
    "log_dir_under_a_file": '[gcs]\nlog_dir = "case.toml/logs"\n' + _V,
    "deep_arrays": "[gcs]\nx = " + "[" * 5000 + "]" * 5000 + "\n" + _V,
    "int_5000_digits": "[gcs]\nsystem_id = " + "9" * 5000 + "\n" + _V,
    "gcs_not_a_table": "gcs = 1\n" + _V,
    "vehicle_not_an_array": "[vehicle]\nsystem_id = 1\n",
    "endpoint_missing": "[[vehicle]]\nsystem_id = 1\n",
    "endpoint_unicode_port": '[[vehicle]]\nsystem_id = 1\nendpoint = "udpout:h:１８"\n',
    "zenoh_endpoint_typo": '[zenoh]\nconnect = ["tcp:router:7447"]\n' + _V,
    "drca_bool": "[drca]\neps_m_s = true\n" + _V,
    "mocap_options_int": "[mocap]\noptions = {rate = 100}\n" + _V,
    "gcs_system_id_true": "[gcs]\nsystem_id = true\n" + _V,
    "log_dir_name_too_long": '[gcs]\nlog_dir = "' + "a" * 5000 + '"\n' + _V,
    "offset_int_beyond_float": "[mocap]\noffset_m = [1" + "0" * 400 + ", 0, 0]\n" + _V,
}
BAD_CONFIGS: dict[str, tuple[str, bytes]] = {
    name: (_BAD_CONFIG_ERRORS[name], text if isinstance(text, bytes) else text.encode())
    for name, text in _BAD_CONFIG_TEXTS.items()}
"""Bad configs from issue 10 (and a few more): name -> (what the one-line error says, file)."""

#: Values a config mutation puts in place of one ``key = value``.
_HOSTILE_VALUES = tuple(v.encode() for v in (
    "true", "false", "1.0", "-1", "0", "70000", "nan", "inf", "-inf", '"x"', '""', "[]", "{}",
    "1e9", "1e308", '"h:99999"', '"udpin:h:0"', '"tcp/x:1"', '["tcp/x:1"]', "[[1, 2], [3]]",
    "[1, 2, 3]", '"yes"', '"１２"', "9" * 30, '"/proc/x"', '"/"', '"' + "a" * 10_000 + '"',
    "2024-01-01", "{a = 1}", '"\\u0000"',
))
_CONFIG_PIECES = tuple(p.encode() for p in (
    "[", "]", "[[vehicle]]\n", "[gcs]\n", "[mocap]\n", "[zenoh]\n", "[fleet]\n", "=", '"', "'",
    "\n", "\0", "\ufeff", "[drca]\nd_sep_m = 0\n", "[geofence]\nmargin_m = -1\n",
    _V, "a.b.c = 1\n", "x = [" * 300,
))


def replace_value(rng: random.Random, data: bytes, _: list[bytes]) -> bytes:
    lines = data.split(b"\n")
    spots = [i for i, line in enumerate(lines) if b"=" in line and not line.startswith(b"#")]
    if not spots:
        return data
    i = rng.choice(spots)
    key = lines[i].split(b"=", 1)[0]
    lines[i] = key + b"= " + rng.choice(_HOSTILE_VALUES)
    return b"\n".join(lines)


CONFIG_MUTATORS: dict[str, Mutator] = {
    **COMMON,
    "replace_value": replace_value,
    "replace_value_2": replace_value,   # values are the commonest mistake: twice the weight
    "insert": lambda rng, d, c: insert(rng, d, c, _CONFIG_PIECES),
    "nest_arrays": lambda rng, d, c: nest(rng, b"x = " + d, c, (b"[", b"]"), b"1"),
}


class ConfigFuzz(FileCaseClass):
    name = "config"
    suffix = ".toml"
    default_cases = 10_000
    description = ("the bad configs of issue 10 (`bench.fuzz.BAD_CONFIGS`), then mutations of "
                   "`config/*.toml`, loaded by `gcs.settings.load_settings` as `drca-gcs run` does")

    def __init__(self, workdir: Path) -> None:
        super().__init__(workdir)
        self.corpus = [p.read_bytes() for p in sorted((ROOT / "config").glob("*.toml"))]

    def cases(self, n: int, seed: int) -> Iterator[Case]:
        rng = random.Random(seed)
        fixed = [Case(name, data) for name, (_, data) in BAD_CONFIGS.items()]
        yield from fixed[:n]
        for _ in range(n - len(fixed)):
            yield mutate(rng, rng.choice(self.corpus), self.corpus, CONFIG_MUTATORS)

    def check(self, path: Path) -> None:
        from gcs.settings import load_settings

        load_settings(path)

    def cli_args(self, path: Path) -> list[str]:
        return ["run", "--config", str(path), "--mission", str(path)]


CLASSES: list[type[CaseClass]] = [MissionFuzz, ConfigFuzz]
"""The file case classes; add one here (and it gets its own BENCHMARKS.md section)."""


def all_classes() -> list[type[CaseClass]]:
    """The file classes and the datagram classes (bench/fuzz_datagrams.py: MAVLink, mocap)."""
    from bench.fuzz_datagrams import DATAGRAM_CLASSES

    return [*CLASSES, *DATAGRAM_CLASSES]


# -- running and reporting ----------------------------------------------------------------------
@dataclass
class Tally:
    counts: Counter[str]
    by_kind: dict[str, Counter[str]]
    worst_cpu_s: float
    worst_wall_s: float
    examples: dict[str, str]
    """First message (or case kind) of each bad outcome."""


def run_class(cls: CaseClass, n: int, seed: int,
              progress: Callable[[int], None] | None = None) -> Tally:
    tally = Tally(Counter(), {}, 0.0, 0.0, {})
    for i, case in enumerate(cls.cases(n, seed)):
        result = cls.run(case)
        tally.counts[result.outcome] += 1
        tally.by_kind.setdefault(case.kind, Counter())[result.outcome] += 1
        tally.worst_cpu_s = max(tally.worst_cpu_s, result.cpu_s)
        tally.worst_wall_s = max(tally.worst_wall_s, result.wall_s)
        if result.outcome not in ("accepted", "rejected"):
            tally.examples.setdefault(result.outcome, f"{case.kind}: {result.message}")
        if progress is not None and (i + 1) % 5000 == 0:
            progress(i + 1)
    return tally


def report(cls: CaseClass, tally: Tally, n: int, seed: int, elapsed_s: float) -> str:
    lines = [
        f"## Fuzz: {cls.name} (`bench/fuzz.py`)",
        "",
        f"Command: `.venv/bin/python bench/fuzz.py --classes {cls.name} --cases {n} "
        f"--seed {seed} --write BENCHMARKS.md`. Cases: {cls.description}.",
        f"Limits per case: {LIMIT_S:g} s CPU, {LIMIT_MB:g} MB peak RSS. {n} cases in "
        f"{elapsed_s:.0f} s; slowest case {tally.worst_cpu_s * 1e3:.0f} ms CPU "
        f"({tally.worst_wall_s * 1e3:.0f} ms wall); peak RSS of the whole run "
        f"{peak_rss_mb():.0f} MB.",
        "",
        "| outcome | cases |",
        "|---|---:|",
    ]
    lines += [f"| {name} | {tally.counts[name]} |" for name in OUTCOMES]
    lines += ["", "| case kind | " + " | ".join(OUTCOMES) + " |",
              "|---|" + "---:|" * len(OUTCOMES)]
    for kind in sorted(tally.by_kind, key=lambda k: -sum(tally.by_kind[k].values())):
        counts = tally.by_kind[kind]
        lines.append(f"| {kind} | " + " | ".join(str(counts[o]) for o in OUTCOMES) + " |")
    for outcome, example in tally.examples.items():
        lines.append(f"\nFirst {outcome}: `{example[:200]}`")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    classes = all_classes()
    ap.add_argument("--classes", default=",".join(c.name for c in classes))
    ap.add_argument("--cases", type=int, help="cases per class (default: each class's own)")
    ap.add_argument("--seed", type=int, default=10)
    ap.add_argument("--write", type=Path, help="update this markdown file's fuzz_* sections")
    args = ap.parse_args()
    wanted = args.classes.split(",")
    unknown = set(wanted) - {c.name for c in classes}
    if unknown:
        ap.error(f"unknown classes {sorted(unknown)}")
    bad = 0
    for cls_type in classes:
        if cls_type.name not in wanted:
            continue
        n = args.cases or cls_type.default_cases
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix=f"fuzz_{cls_type.name}_") as workdir:
            cls = cls_type(Path(workdir))
            tally = run_class(cls, n, args.seed,
                              lambda i, name=cls.name: print(f"{name}: {i} cases", flush=True))
        text = report(cls, tally, n, args.seed, time.perf_counter() - t0)
        print(text)
        bad += n - tally.counts["accepted"] - tally.counts["rejected"]
        if args.write:
            write_section(args.write, f"fuzz_{cls.name}", text)
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
