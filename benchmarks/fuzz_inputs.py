"""Fuzzer with figures (issue 23): seeded mutants of KRL programs and robot files through the real pipeline.

Every mutant is run in-process, as the command line runs it:

* a program mutant (``examples/*.src``, ``tests/data/**/*.src`` with its ``.dat``, sometimes the ``.dat``
  mutated instead): ``load_program`` on ``kr210`` (with the test data's ``$config.dat``), then
  ``evaluate_program`` with the controller planner (``viaopt evaluate``); every ``--optimize-every``-th
  one also goes through ``optimize_program`` (``viaopt optimize``; energy or time, one via-point, one
  start, one worker, only the first optimizable motion, so that it stays bounded);
* a robot-file mutant (``viaopt/robot/data/*.toml``, ``examples/robots/*.toml``, their URDFs beside
  it): ``load_robot`` and ``describe`` (``viaopt robots``), then ``examples/T1.src`` evaluated on it.

Each outcome is one class: ``result`` (every figure of the result finite and not None; the ``optimize`` JSON's ``t_thr_s``/``initial``/``optimized``
of a motion it did not optimize, null by design with the reason in its ``message``, are only counted,
as ``not_optimized_nulls``), ``input_error``
(an :class:`~viaopt.errors.InputError`, :class:`~viaopt.errors.PlanningError` or
:class:`~viaopt.errors.RobotFileError` with a message), ``NULL`` (a result with a non-finite or None
figure: the JSON would hold ``null``), ``INTERNAL`` (any other exception, or a viaopt error without a
message) or ``SLOW`` (longer than ``--timeout`` s, 10 by default: a SIGALRM stops it; a worker stuck in
compiled code past ``--hard-timeout`` s is ended and counted SLOW).

The mutants are a function of ``(--seed, index)`` only, so a run with any ``--jobs`` gives the same
mutants and, but for times, the same classes.  Findings (INTERNAL, SLOW, NULL) are deduplicated by
class, exception type and top viaopt frame, each with its first mutant, the changed lines as a
reproducer snippet and the command that writes the mutant's files.  ``--findings`` (default
``/tmp/fuzz_findings.json``) is rewritten every few seconds while the run goes on.

    python benchmarks/fuzz_inputs.py --n 20000 --seed 23 --jobs 2
    python benchmarks/fuzz_inputs.py --seed 23 --only 1234 --dump /tmp/m1234   # write one mutant's files

Prints one JSON object: counts per class (and per kind of input), the slowest mutant, wall time, findings.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import os
import random
import re
import shutil
import signal
import sys
import tempfile
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KRL = ROOT / "tests" / "data" / "krl"
ROBOT_DIRS = (ROOT / "viaopt" / "robot" / "data", ROOT / "examples" / "robots")
ROBOT_PROGRAM = ROOT / "examples" / "T1.src"
CLASSES = ("result", "input_error", "NULL", "INTERNAL", "SLOW")


# ----------------------------------------------------------------------------- corpus


def program_corpus() -> list[tuple[Path, Path | None, Path | None]]:
    """(program, its .dat or None, the extra data file its folder needs or None), sorted."""
    srcs = sorted((ROOT / "examples").glob("*.src")) + sorted((ROOT / "tests" / "data").rglob("*.src"))
    out = []
    for s in srcs:
        dats = sorted(d for d in s.parent.iterdir() if d.stem.lower() == s.stem.lower() and d.suffix.lower() == ".dat")
        config = s.parent / "$config.dat" if (s.parent / "$config.dat").exists() else \
            KRL / "config.dat" if KRL in s.parents else None
        out.append((s, dats[0] if dats else None, config))
    return out


def robot_corpus() -> list[Path]:
    """The shipped robot files, sorted."""
    return [f for d in ROBOT_DIRS for f in sorted(d.glob("*.toml"))]


# ----------------------------------------------------------------------------- mutations

NUM_RE = re.compile(rb"-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")
#: numbers known from issue 23 (and 14): denormals, the edges of the double range, NaN, KRL's limits
SPECIAL_NUMBERS = [b"4.9E-324", b"1E-320", b"5e-324", b"2.2E-308", b"1e-308", b"1e308", b"-1e308",
                   b"1.7976931348623157E308", b"3.4E38", b"NaN", b"nan", b"inf", b"-inf", b"1e400", b"0", b"-0",
                   b"0.0", b"-1", b"2147483647", b"2147483648", b"-2147483649", b"9" * 320, b"1E-45", b"1e30",
                   b"'HFFFFFFFF'", b"'B1111'", b"100000000", b"1E-7", b"", b"3600", b"3600.0001"]
SPECIAL_LINES = [
    b"$OV_PRO=0", b"$OV_PRO=1E-320", b"$OV_PRO=150", b"$VEL_AXIS[1]=4.9E-324", b"$ACC_AXIS[1]=4.9E-324",
    b"$ACC_AXIS[2]=1E-320", b"$VEL_AXIS[3]=1E-45", b"$APO.CPTP=1E-320", b"$APO.CPTP=1e308",
    b"BAS(#VEL_PTP,4.9E-324)", b"BAS(#ACC_PTP,1E-320)", b"BAS(#VEL_PTP,1e308)", b"BAS(#VEL_PTP,NaN)",
    b"WAIT SEC 3600", b"WAIT SEC 3599.9", b"WAIT SEC 1E308", b"WAIT SEC 4.9E-324", b"WAIT SEC NaN",
    b"DECL INT A[2147483648]", b"DECL REAL X[99999999999]", b"DECL E6AXIS P[1E9]", b"DECL INT B[-1]",
    b"DECL INT C[0]", b"DECL INT D[100000,100000]", b"DECL INT E[2147483647]", b"DECL REAL F[1e308]",
    b"DECL E6AXIS G[4.9E-324]", b"DECL INT H=2147483648", b"DECL REAL R=1E-320",
    b"PTP {A1 4.9E-324, A2 -90, A3 90, A4 0, A5 0, A6 0}", b"PTP {A1 0, A2 -90, A3 90, A4 0, A5 0, A6 1E-320}",
    b"PTP {A1 1e308}", b"PTP {A1 NaN}", b"PTP {A1 0, A2 -90, A3 90, A4 0, A5 0, A6 0} C_PTP",
    b"PTP XHOME", b"PTP $POS_ACT", b"PTP {X 1e308, Y 0, Z 0, A 0, B 0, C 0}",
    b"PTP {X 1000, Y 0, Z 4.9E-324, A 0, B 0, C 0, S 2, T 35}",
    b"$TOOL={X 1e308, Y 0, Z 0, A 0, B 0, C 0}", b"$BASE={X 0, Y 0, Z 0, A NaN, B 0, C 0}",
    b"$LOAD.M=1e308", b"FOR I=1 TO 2147483647", b"FOR I=1 TO 100000", b"ENDFOR", b"LOOP", b"ENDLOOP",
    b"X = 1/0", b"X = 1E308*10", b"X = 4.9E-324/2", b"BAS(#INITMOV,0)", b"BAS(#PTP_PARAMS,4.9E-324)",
    b"PDAT_ACT={VEL 1E-320, ACC 4.9E-324, APO_DIST 1e308}", b"&ACCESS RVO", b"DEF", b"END", b";FOLD", b";ENDFOLD",
    b"\x00", b"; \xff\xfe\x81 comment in Windows-1252 or worse \x9d\xc3", b"\xef\xbb\xbf; BOM mid-file",
]
#: share of the edits that insert a 5 MB line (each such mutant reads 5 MB: kept rare)
HUGE_LINE_SHARE = 0.005
NEST = [b"(" * 60 + b"1" + b")" * 60, b"-" * 3000 + b"1", b"NOT " * 600 + b"TRUE", b"{A1 " * 80 + b"}" * 80]
ROBOT_VALUES = ["0", "-0.0", "1e-308", "5e-324", "4.9e-324", "1e-320", "2.2e-308", "1e308", "-1e308", "1e300",
                "nan", "inf", "-inf", "-1", "1e-12", "1e12", "1" + "0" * 400, "-" + "9" * 30, "true", '"x"',
                "[]", "[1e308, 1e308, 1e308]", "[5e-324, 0, 0]", "{}", "3600", "1e-6", "1e6"]


def _lines(data: bytes) -> list[bytes]:
    return data.splitlines(keepends=True) or [b""]


def _motion_lines(lines: list[bytes]) -> list[int]:
    return [i for i, ln in enumerate(lines) if re.match(rb"\s*S?PTP\b", ln, re.I)]


def mutate_program(rng: random.Random, data: bytes) -> tuple[bytes, str]:
    """One to three edits of a KRL file (random bytes, tokens and lines, and the issue's inputs)."""
    done = []
    for _ in range(rng.randint(1, 3)):
        lines = _lines(data)
        i = rng.randrange(len(lines))
        op = "huge_line" if rng.random() < HUGE_LINE_SHARE else \
            rng.choice(["special_number", "special_number", "special_line", "special_line", "zero_length",
                        "start_is_target", "holds", "non_utf8_comment", "decl_dims", "del_line", "dup_line",
                        "swap_lines", "flip", "insert_byte", "truncate", "number", "brace", "nest", "token"])
        if op == "special_number" or op == "number":
            spans = [m.span() for m in NUM_RE.finditer(data)]
            if spans:
                a, b = rng.choice(spans)
                new = rng.choice(SPECIAL_NUMBERS) if op == "special_number" else \
                    rng.choice([repr(rng.uniform(-400, 400)), str(rng.randint(-10**6, 10**6)),
                                f"{rng.choice('123456789')}E{rng.randint(-330, 330)}"]).encode()
                data = data[:a] + new + data[b:]
        elif op == "special_line":
            lines.insert(i, rng.choice(SPECIAL_LINES) + rng.choice([b"\n", b"\r\n"]))
            data = b"".join(lines)
        elif op == "zero_length":  # PTP P1 twice
            ms = _motion_lines(lines)
            if ms:
                k = rng.choice(ms)
                lines.insert(k, lines[k] if lines[k].endswith(b"\n") else lines[k] + b"\n")
                data = b"".join(lines)
        elif op == "start_is_target":  # a motion to where the program starts
            ms = _motion_lines(lines)
            if len(ms) >= 2:
                lines[rng.choice(ms[1:])] = lines[ms[0]] if lines[ms[0]].endswith(b"\n") else lines[ms[0]] + b"\n"
                data = b"".join(lines)
        elif op == "holds":  # WAIT SEC summing over 3600 s
            ms = _motion_lines(lines) or [i]
            for _ in range(rng.randint(2, 5)):
                lines.insert(rng.choice(ms) + 1, b"WAIT SEC " + rng.choice([b"3600", b"1800", b"1000", b"3599.99"])
                             + b"\n")
            data = b"".join(lines)
        elif op == "huge_line":
            body = rng.choice([b";" + b"c" * 5_000_000, b"X = " + b"1+" * 2_500_000 + b"1", b"A" * 5_000_000,
                               b"PTP {A1 " + b"0" * 5_000_000 + b"}", b"DECL INT A[" + b"9" * 100_000 + b"]"])
            lines.insert(i, body + b"\n")
            data = b"".join(lines)
        elif op == "non_utf8_comment":
            junk = bytes(rng.choice([0xFF, 0xFE, 0x81, 0x9D, 0xC3, 0xE9, 0x80, 0xA0]) for _ in range(rng.randint(1, 6)))
            cs = [k for k, ln in enumerate(lines) if b";" in ln]
            if cs and rng.random() < 0.7:
                k = rng.choice(cs)
                at = lines[k].index(b";") + 1
                lines[k] = lines[k][:at] + junk + lines[k][at:]
            else:
                lines.insert(i, b";" + junk + b"\n")
            data = b"".join(lines)
        elif op == "decl_dims":
            n = rng.choice([b"2147483648", b"99999999999", b"-1", b"0", b"1E9", b"1e308", b"4.9E-324", b"NaN",
                            b"100000,100000", b"2147483647", b"65536,65536,65536"])
            lines.insert(i, b"DECL " + rng.choice([b"INT", b"REAL", b"E6AXIS", b"BOOL", b"CHAR"]) + b" Z" +
                         str(rng.randrange(100)).encode() + b"[" + n + b"]\n")
            data = b"".join(lines)
        elif op == "del_line":
            del lines[i]
            data = b"".join(lines)
        elif op == "dup_line":
            lines.insert(i, lines[i])
            data = b"".join(lines)
        elif op == "swap_lines":
            j = rng.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
            data = b"".join(lines)
        elif op in ("flip", "insert_byte", "truncate", "brace", "nest", "token"):
            buf = bytearray(data)
            k = rng.randrange(len(buf) + 1)
            if op == "flip" and buf:
                for _ in range(rng.randint(1, 4)):
                    buf[rng.randrange(len(buf))] = rng.randrange(256)
            elif op == "insert_byte":
                buf[k:k] = bytes([rng.choice(b"{},;[]=$#\"':.()\r\n\x00\xff\x81&")])
            elif op == "truncate":
                del buf[k:]
            elif op == "brace":
                buf[k:k] = rng.choice([b"{", b"}", b"(", b")", b"[", b"]", b"{{", b"}}", b","])
            elif op == "nest":
                buf[k:k] = rng.choice(NEST)
            else:  # a keyword or name from elsewhere in the file
                words = re.findall(rb"[$#A-Za-z_][A-Za-z0-9_.]*", data)
                if words:
                    buf[k:k] = b" " + rng.choice(words) + b" "
            data = bytes(buf)
        done.append(op)
    return data, "+".join(done)


def mutate_robot(rng: random.Random, text: bytes) -> tuple[bytes, str]:
    """One to three edits of a robot file: special values for keys, lines, bytes, types, tables."""
    done = []
    for _ in range(rng.randint(1, 3)):
        lines = _lines(text)
        i = rng.randrange(len(lines))
        op = rng.choice(["value", "value", "value", "value", "scale", "scale", "scale", "scale", "del_line",
                         "dup_line", "swap_lines", "flip", "non_utf8", "truncate", "unknown_key", "string",
                         "controller", "table", "array"])
        if op == "scale":  # a plausible robot: one number scaled by 10^U(-3, 3), mostly still loadable
            spans = [mm.span(2) for mm in re.finditer(rb"(?m)^(\s*[A-Za-z_0-9]+\s*=\s*)(-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)",
                                                       b"".join(lines))]
            if spans:
                data = b"".join(lines)
                a, b = rng.choice(spans)
                lines = [data[:a] + repr(float(data[a:b]) * 10.0 ** rng.uniform(-3, 3)).encode() + data[b:]]
        elif op == "value":
            ks = [k for k, ln in enumerate(lines) if re.match(rb"\s*[A-Za-z_0-9]+\s*=", ln)]
            if ks:
                k = rng.choice(ks)
                m = re.match(rb"(\s*[A-Za-z_0-9]+\s*=\s*)([^#\n]*)(.*)", lines[k], re.S)
                lines[k] = m.group(1) + rng.choice(ROBOT_VALUES).encode() + b" " + m.group(3)
                op = "value:" + m.group(1).split(b"=")[0].strip().decode("ascii", "replace")
        elif op == "del_line":
            del lines[i]
        elif op == "dup_line":
            lines.insert(i, lines[i])
        elif op == "swap_lines":
            j = rng.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "flip":
            buf = bytearray(b"".join(lines))
            for _ in range(rng.randint(1, 3)):
                if buf:
                    buf[rng.randrange(len(buf))] = rng.randrange(256)
            lines = [bytes(buf)]
        elif op == "non_utf8":
            cs = [k for k, ln in enumerate(lines) if b"#" in ln] or [i]
            k = rng.choice(cs)
            lines[k] = lines[k].replace(b"#", b"# \xff\xfe ", 1) if b"#" in lines[k] else b"# \x81\n" + lines[k]
        elif op == "truncate":
            data = b"".join(lines)
            lines = [data[:rng.randrange(len(data) + 1)]]
        elif op == "unknown_key":
            lines.insert(i, rng.choice([b"gear_ration = 1\n", b"P_BRK_W = 1\n", b"zzz = 1\n", b"max_jerk = 1\n"]))
        elif op == "string":
            ss = [k for k, ln in enumerate(lines) if b'"' in ln]
            if ss:
                k = rng.choice(ss)
                new = rng.choice([b'"joint_9"', b'""', b'"../nope.urdf"', b'"A1"', b'"dist:nope:x"',
                                  b'"package:os:x.urdf"', b'"time"', b'"\\u0000"'])
                lines[k] = re.sub(rb'"[^"]*"', lambda _m, new=new: new, lines[k], count=1)
        elif op == "controller":
            lines.append(rng.choice([b'\n[controller]\nsync = "time"\n', b'\n[controller]\nblend_rule = "replan"\n',
                                     b'\n[controller]\nblend_rule = "none"\nsync = "time"\n']))
        elif op == "table":
            lines.insert(i, rng.choice([b"[[axes]]\n", b"[payload]\n", b"[energy]\n", b"[counterbalance]\naxis = 7\n",
                                        b"axes = 1\n", b"[[axes.friction]]\ntemperature_C = 1e308\n"]))
        else:  # array lengths and contents
            arr = [k for k, ln in enumerate(lines) if b"[" in ln and b"=" in ln]
            if arr:
                k = rng.choice(arr)
                new = rng.choice([b"[]", b"[1]", b"[1e308, 0, 0]", b"[nan, 0, 0]", b"[0, 0, 0, 0]",
                                  b"[5e-324, 5e-324, 5e-324]", b'["a", 0, 0]'])
                lines[k] = re.sub(rb"\[[^\]]*\]", lambda _m, new=new: new, lines[k], count=1)
        done.append(op)
        text = b"".join(lines)
    return text, "+".join(done)


# ----------------------------------------------------------------------------- one mutant


def plan_mutant(seed: int, n: int, optimize_every: int, robot_share: float = 0.2) -> dict:
    """What mutant ``n`` of ``seed`` is: its kind, source files and mutated bytes (deterministic); a share
    ``robot_share`` of the mutants are robot files."""
    rng = random.Random(seed * 1_000_003 + n)
    if rng.random() < robot_share:
        robots = robot_corpus()
        f = robots[rng.randrange(len(robots))]
        data, what = mutate_robot(rng, f.read_bytes())
        return {"n": n, "kind": "robot", "source": f, "what": what, "files": {f.name: data}, "base": f.read_bytes()}
    progs = program_corpus()
    src, dat, config = progs[rng.randrange(len(progs))]
    raw = src.read_bytes()
    files = {src.name: raw}
    if dat is not None:
        files[dat.name] = dat.read_bytes()
    if dat is not None and rng.random() < 0.25:
        mutated, what = mutate_program(rng, files[dat.name])
        files[dat.name], what, target = mutated, "dat:" + what, dat
    else:
        mutated, what = mutate_program(rng, raw)
        files[src.name], target = mutated, src
    kind = "optimize" if optimize_every and n % optimize_every == optimize_every - 1 else "program"
    return {"n": n, "kind": kind, "source": src, "config": config, "what": what, "files": files,
            "mutated": target, "base": target.read_bytes(), "objective": rng.choice(["energy", "time"])}


class _Timeout(BaseException):
    """Raised by the SIGALRM handler (a BaseException, so that no ``except Exception`` swallows it)."""


def _alarm(signum, frame):
    raise _Timeout()


_STATE: dict = {}


def _worker_init(hard_timeout: float) -> None:
    import warnings

    warnings.simplefilter("ignore")
    _STATE["tmp"] = Path(tempfile.mkdtemp(prefix="viaopt_fuzz_"))
    _STATE["hard"] = hard_timeout
    signal.signal(signal.SIGALRM, _alarm)
    import viaopt.app  # noqa: F401 - imports and the robot loaded before the first mutant's clock starts

    _kr210()


def _forget_state() -> None:
    """Drop this worker's robot and the per-thread model caches."""
    from viaopt.robot import model

    _STATE.pop("kr210", None)
    model._THREAD_DATA.__dict__.clear()


def _kr210():
    if "kr210" not in _STATE:
        from viaopt.robot import load_robot

        _STATE["kr210"] = load_robot("kr210")
    return _STATE["kr210"]


#: the ``optimize`` JSON's keys that are null, by design, for a motion the optimizer did not run on (its
#: ``message`` says why): counted apart (``not_optimized_nulls``), not as NULL
NOT_OPTIMIZED_NULLS = ("t_thr_s", "initial", "optimized")


def _not_optimized(motion: dict) -> bool:
    """A motion record of the ``optimize`` JSON without an optimization result (none was run for it)."""
    return "evaluations" in motion and motion.get("evaluations") == 0 and "claimed" not in motion \
        and motion.get("improved") is False and bool(motion.get("message"))


def not_optimized_nulls(obj) -> int:
    """How many ``None`` of :data:`NOT_OPTIMIZED_NULLS` the result's not-optimized motion records hold."""
    if isinstance(obj, dict):
        own = sum(1 for k in NOT_OPTIMIZED_NULLS if k in obj and obj[k] is None) if _not_optimized(obj) else 0
        return own + sum(not_optimized_nulls(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return sum(not_optimized_nulls(v) for v in obj)
    return 0


def non_finite_figures(obj, path: str = "") -> list[str]:
    """Paths of the figures in a JSON-like result that would print as ``null``: non-finite numbers, and
    ``None`` under a key that names a figure (a unit suffix or a ratio)."""
    import numpy as np

    figure = re.compile(r"(_s|_J|_W|_kg|_m|_deg|_rad|_Nm|ratio|percent|_pct|time|energy|power)$", re.I)
    out = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            if v is None and k in NOT_OPTIMIZED_NULLS and _not_optimized(obj):
                continue
            if v is None and figure.search(str(k)):
                out.append(f"{path}.{k}")
            else:
                out += non_finite_figures(v, f"{path}.{k}")
    elif isinstance(obj, (list, tuple)):
        for k, v in enumerate(obj):
            out += non_finite_figures(v, f"{path}[{k}]")
    elif isinstance(obj, np.ndarray):
        if obj.dtype.kind in "fc" and not np.all(np.isfinite(obj)):
            out.append(path)
    elif isinstance(obj, (float, np.floating)) and not math.isfinite(float(obj)):
        out.append(path)
    return out


def _pipeline(m: dict, d: Path) -> dict:
    """Run mutant ``m`` (files written to ``d``) as the command line does; returns the JSON-like result."""
    from viaopt.app import evaluate_program, load_program, optimization_dict, optimize_program
    from viaopt.app.optimize import build_options
    from viaopt.errors import InputError, PlanningError
    from viaopt.planning.select import planner_from_name
    from viaopt.robot import load_robot

    if m["kind"] == "robot":
        rb = load_robot(robot_file=d / m["source"].name)
        out = {"describe": rb.describe()}
        prog = load_program(ROBOT_PROGRAM, rb, [])
        try:
            ev = evaluate_program(prog, rb, planner_from_name("controller"))
        except PlanningError as e:  # as `viaopt evaluate` turns it into its exit 2
            raise InputError(f"{ROBOT_PROGRAM}: cannot be run on {rb.name} within its limits: {e}") from None
        out["evaluate"] = ev.as_dict()
        return out
    rb = _kr210()
    prog = load_program(d / m["source"].name, rb, [m["config"]] if m["config"] is not None else [])
    if m["kind"] == "program":
        try:
            ev = evaluate_program(prog, rb, planner_from_name("controller"))
        except PlanningError as e:
            raise InputError(f"{prog.path}: cannot be run on {rb.name} within its limits: {e}") from None
        return ev.as_dict()
    first = next((pm.number for pm in prog.motions if pm.optimizable), None)
    opts = build_options(m["objective"], 1, 1, 1, False, 0, robot=rb)
    res = optimize_program(prog, rb, opts, planner_from_name("controller"), motion=first)
    return optimization_dict(res, rb.energy.P_hold_W, robot=rb)


def _top_frame(tb) -> str:
    """``file:line function`` of the innermost viaopt frame of a traceback (else the innermost frame)."""
    frames = traceback.extract_tb(tb)
    ours = [f for f in frames if "/viaopt/" in f.filename.replace(os.sep, "/")] or frames
    f = ours[-1]
    rel = f.filename.replace(os.sep, "/")
    rel = rel[rel.index("viaopt/"):] if "viaopt/" in rel else rel
    return f"{rel}:{f.lineno} {f.name}"


def _stages(tb) -> tuple[str, str]:
    """(the outermost viaopt function, ``file:line function`` of the innermost) of a traceback."""
    frames = [f for f in traceback.extract_tb(tb) if "/viaopt/" in f.filename.replace(os.sep, "/")]
    if not frames:
        return "the fuzzer", "?"
    return frames[0].name, _top_frame(tb)


def run_mutant(seed: int, n: int, optimize_every: int, timeout: float, robot_share: float = 0.2) -> dict:
    """Write mutant ``n``'s files to this worker's folder, run it under a SIGALRM timeout, classify it."""
    import faulthandler

    from viaopt.errors import ViaoptError

    m = plan_mutant(seed, n, optimize_every, robot_share)
    d = _STATE["tmp"] / "m"
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir(parents=True)
    for name, data in m["files"].items():
        (d / name).write_bytes(data)
    if m["kind"] == "robot":
        for urdf in m["source"].parent.glob("*.urdf"):
            (d / urdf.name).write_bytes(urdf.read_bytes())
    out = {"n": n, "kind": m["kind"], "source": str(m["source"].relative_to(ROOT)), "what": m["what"]}
    faulthandler.dump_traceback_later(_STATE["hard"], exit=True)  # stuck in compiled code: end the worker
    t0 = time.perf_counter()
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        res = _pipeline(m, d)
        signal.setitimer(signal.ITIMER_REAL, 0)
        bad = non_finite_figures(res)
        out["not_optimized_nulls"] = not_optimized_nulls(res)
        out.update(cls="NULL", type="null figure", frame=", ".join(bad[:4])) if bad else out.update(cls="result")
    except _Timeout as e:
        stage, inner = _stages(e.__traceback__)
        out.update(cls="SLOW", type=f"timeout in {stage}", frame=f"more than {timeout:g} s, stopped in {inner}")
        _forget_state()  # the interrupted code may have left a cache half-built
    except ViaoptError as e:
        signal.setitimer(signal.ITIMER_REAL, 0)
        if str(e).strip():
            out.update(cls="input_error", type=type(e).__name__, message=str(e)[:300])
        else:
            out.update(cls="INTERNAL", type=f"{type(e).__name__} without a message", frame=_top_frame(e.__traceback__))
    except Exception as e:  # noqa: BLE001 - the point: every other exception is a finding
        signal.setitimer(signal.ITIMER_REAL, 0)
        out.update(cls="INTERNAL", type=type(e).__name__, frame=_top_frame(e.__traceback__), message=str(e)[:300])
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        faulthandler.cancel_dump_traceback_later()
    out["time_s"] = time.perf_counter() - t0
    return out


# ----------------------------------------------------------------------------- reporting


def snippet(seed: int, n: int, optimize_every: int, robot_share: float = 0.2, width: int = 160,
            max_lines: int = 12) -> str:
    """The mutant's changed lines (a unified diff, long lines cut) as a reproducer snippet."""
    m = plan_mutant(seed, n, optimize_every, robot_share)
    name = m["source"].name if m["kind"] == "robot" else m["mutated"].name
    new = m["files"][name]
    a = m["base"].decode("utf-8", "backslashreplace").splitlines()
    b = new.decode("utf-8", "backslashreplace").splitlines()
    diff = [ln if len(ln) <= width else f"{ln[:width]}... ({len(ln)} characters)"
            for ln in difflib.unified_diff(a, b, name, name + " (mutant)", n=1, lineterm="")][2:]
    if len(diff) > max_lines:
        diff = diff[:max_lines] + [f"... ({len(diff) - max_lines} more diff lines)"]
    return "\n".join(diff)


def dump(seed: int, n: int, optimize_every: int, out: Path, robot_share: float = 0.2) -> list[Path]:
    """Write mutant ``n``'s files (and, for a robot file, its URDFs) to ``out``."""
    m = plan_mutant(seed, n, optimize_every, robot_share)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, data in m["files"].items():
        (out / name).write_bytes(data)
        written.append(out / name)
    if m["kind"] == "robot":
        for urdf in m["source"].parent.glob("*.urdf"):
            shutil.copy(urdf, out / urdf.name)
    return written


class Tally:
    """Counts per class and kind, the slowest mutant, deduplicated findings; writes the findings file."""

    def __init__(self, args):
        self.args = args
        self.counts = {c: 0 for c in CLASSES}
        self.by_kind: dict[str, dict[str, int]] = {}
        self.input_types: dict[str, int] = {}
        self.slowest = {"time_s": 0.0}
        self.times: dict[str, dict] = {}
        self.not_optimized_nulls = 0
        self.findings: dict[str, dict] = {}
        self.t0 = time.perf_counter()
        self.done = 0
        self.last_write = 0.0

    def add(self, r: dict) -> None:
        self.done += 1
        c = r["cls"]
        self.counts[c] += 1
        k = self.by_kind.setdefault(r["kind"], {x: 0 for x in CLASSES})
        k[c] += 1
        self.not_optimized_nulls += r.get("not_optimized_nulls", 0)
        if c == "input_error":
            self.input_types[r["type"]] = self.input_types.get(r["type"], 0) + 1
        t = self.times.setdefault(r["kind"], {"mutants": 0, "total_s": 0.0, "over_1_s": 0, "over_5_s": 0})
        t["mutants"] += 1
        t["total_s"] += r["time_s"]
        t["over_1_s"] += r["time_s"] > 1.0
        t["over_5_s"] += r["time_s"] > 5.0
        if r["time_s"] > self.slowest["time_s"]:
            self.slowest = {"time_s": round(r["time_s"], 3), "n": r["n"], "kind": r["kind"], "source": r["source"],
                            "what": r["what"], "class": c}
        if c in ("INTERNAL", "SLOW", "NULL"):
            key = f"{c} | {r['type']} | {r.get('frame', '')}" if c != "SLOW" else f"SLOW | {r['kind']} | {r['type']}"
            f = self.findings.get(key)
            if f is None:
                a = self.args
                f = self.findings[key] = {
                    "class": c, "type": r["type"], "top_frame": r.get("frame"), "count": 0, "first_mutant": r["n"],
                    "kind": r["kind"], "source": r["source"], "mutation": r["what"], "message": r.get("message"),
                    "time_s": round(r["time_s"], 3), "reproducer": snippet(a.seed, r["n"], a.optimize_every, a.robot_share),
                    "write_mutant": f"python benchmarks/fuzz_inputs.py --seed {a.seed} --optimize-every "
                                    f"{a.optimize_every} --robot-share {a.robot_share} --only {r['n']} "
                                    f"--dump /tmp/mutant_{r['n']}"}
            f["count"] += 1
        if time.perf_counter() - self.last_write > 5.0:
            self.write()

    def summary(self, final: bool = False) -> dict:
        wall = time.perf_counter() - self.t0
        grouped = {c: [f for f in self.findings.values() if f["class"] == c] for c in ("INTERNAL", "SLOW", "NULL")}
        return {"n": self.args.n, "done": self.done, "final": final, "seed": self.args.seed, "jobs": self.args.jobs,
                "robot_share": self.args.robot_share,
                "timeout_s": self.args.timeout, "optimize_every": self.args.optimize_every,
                "wall_time_s": round(wall, 1), "mutants_per_s": round(self.done / wall, 2) if wall > 0 else None,
                "counts": self.counts, "counts_by_kind": self.by_kind,
                "input_error_types": dict(sorted(self.input_types.items(), key=lambda kv: -kv[1])),
                "slowest": self.slowest, "not_optimized_nulls": self.not_optimized_nulls,
                "time_by_kind": {k: {**v, "total_s": round(v["total_s"], 1),
                                     "mean_s": round(v["total_s"] / v["mutants"], 4)} for k, v in self.times.items()},
                "findings": grouped}

    def write(self, final: bool = False) -> None:
        self.last_write = time.perf_counter()
        p = Path(self.args.findings)
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(json.dumps(self.summary(final), indent=2))
        os.replace(tmp, p)


def _pool(args, jobs: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init, initargs=(args.hard_timeout,))


def _lost(args, n: int) -> dict:
    """The record of mutant ``n`` whose worker ended (hard timeout in compiled code, or a crash)."""
    m = plan_mutant(args.seed, n, args.optimize_every, args.robot_share)
    return {"n": n, "kind": m["kind"], "source": str(m["source"].relative_to(ROOT)), "what": m["what"], "cls": "SLOW",
            "type": "worker ended", "frame": f"hard timeout ({args.hard_timeout:g} s) or crash",
            "time_s": args.hard_timeout}


def run(args) -> dict:
    """Every mutant on ``args.jobs`` processes, a few in flight per process.  A worker that ends (its hard
    timeout in compiled code, or a crash) breaks the pool: the mutants in flight then run one by one in
    a fresh process each, the one that ends its worker again counts SLOW, and the pool starts anew."""
    tally = Tally(args)
    todo = list(range(args.start + args.n - 1, args.start - 1, -1))  # popped from the end: in order
    while todo:
        pool = _pool(args, args.jobs)
        pending: dict = {}
        lost: list[int] = []
        try:
            while (todo or pending) and not lost:
                while todo and len(pending) < 4 * args.jobs:
                    n = todo.pop()
                    pending[pool.submit(run_mutant, args.seed, n, args.optimize_every, args.timeout,
                                        args.robot_share)] = n
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    n = pending.pop(fut)
                    try:
                        tally.add(fut.result())
                    except BrokenProcessPool:
                        lost.append(n)
            lost += list(pending.values())
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
        for n in sorted(lost):
            solo = _pool(args, 1)
            try:
                tally.add(solo.submit(run_mutant, args.seed, n, args.optimize_every, args.timeout,
                                      args.robot_share).result())
            except BrokenProcessPool:
                tally.add(_lost(args, n))
            finally:
                solo.shutdown(wait=False, cancel_futures=True)
    tally.write(final=True)
    return tally.summary(final=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=2000, help="number of mutants (default 2000)")
    ap.add_argument("--seed", type=int, default=23, help="random seed (default 23)")
    ap.add_argument("--start", type=int, default=0, help="index of the first mutant (default 0)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--timeout", type=float, default=10.0, help="SLOW above this many seconds (default 10)")
    ap.add_argument("--hard-timeout", type=float, default=60.0,
                    help="end a worker stuck this long in compiled code (default 60 s)")
    ap.add_argument("--optimize-every", type=int, default=100,
                    help="every k-th program mutant also through optimize (default 100; 0: none)")
    ap.add_argument("--robot-share", type=float, default=0.2, help="share of robot-file mutants (default 0.2)")
    ap.add_argument("--findings", default="/tmp/fuzz_findings.json", help="findings file, rewritten as they come")
    ap.add_argument("--only", type=int, default=None, help="run (or with --dump write) only this mutant")
    ap.add_argument("--dump", type=Path, default=None, help="with --only: write the mutant's files here")
    args = ap.parse_args(argv)
    if args.only is not None:
        if args.dump is not None:
            files = dump(args.seed, args.only, args.optimize_every, args.dump, args.robot_share)
            print(json.dumps({"written": [str(p) for p in files],
                              "snippet": snippet(args.seed, args.only, args.optimize_every, args.robot_share)},
                             indent=2))
            return 0
        _worker_init(args.hard_timeout)
        r = run_mutant(args.seed, args.only, args.optimize_every, args.timeout, args.robot_share)
        print(json.dumps(r, indent=2))
        return 0
    res = run(args)
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
