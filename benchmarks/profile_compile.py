"""Where a cold compile of ua-env's kernels goes: per function, per compiler phase.

Warms the kernel families of :mod:`ua_env.warmup` (all, or those named) in a fresh process
with an empty numba cache (a new temporary ``NUMBA_CACHE_DIR``, unless ``--keep-cache``),
listening to numba's own events:

* ``numba:compile`` fires once per compiled specialisation of a dispatcher (a cache miss);
* ``numba:run_pass`` wraps every compiler pass, with the function it runs on. Inlining
  (``inline="always"``) builds the callee's IR again at every call site, so the count of
  its ``TranslateByteCode`` passes is how many copies of it were made;
* ``numba:llvm_lock`` wraps numba's LLVM work (module optimisation, machine code).

Passes nest (typing a caller compiles its callees), so every time below is *exclusive*:
a pass's own time, without the passes and LLVM work that ran inside it. All of them are
CPU seconds of this process (``time.process_time``), which a busy machine inflates less
than wall time. Three tables:
per family (wall and CPU seconds), per compiler phase, and per function (compiled
specialisations, IR copies, exclusive seconds, share)::

    python benchmarks/profile_compile.py                    # every family
    python benchmarks/profile_compile.py simulate "env step" --top 25

Run it with ``NUMBA_NUM_THREADS=1`` on a busy machine, and read the CPU column.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import defaultdict

#: Compiler passes (numba's own pass names) by phase; a pass not named here is "other".
PHASES = {
    "bytecode -> IR": ("extract_bytecode", "translate_bytecode", "fixup_args", "ir_processing",
                       "rewrite_semantic_constants", "dead_branch_prune",
                       "inline_closure_likes", "generic_rewrites", "with_lifting",
                       "find_literally", "canonicalize_loop_exit", "canonicalize_loop_entry",
                       "make_function_op_code_to_jit_function", "literal_unroll",
                       "transform_literal_unroll_const_list_to_tuple",
                       "mixed_container_unroller", "iter_loop_canonicalisation",
                       "PropagateLiterals", "LiteralPropagation", "simplify_cfg",
                       "reconstruct_ssa", "Rewrite dynamic raises", "dead_code_elimination",
                       "preserve_ir"),
    "IR inlining (inline=\"always\")": ("inline_inlinables", "inline_overloads"),
    "typing": ("nopython_type_inference", "partial_type_inference", "annotate_types",
               "nopython_rewrites", "nopython_supported_feature_validation"),
    "parfors": ("pre_parfor_pass", "parfor_pass", "parfor_fusion_pass",
                "parfor_prelowering_pass", "dump_parfor_diagnostics"),
    "numba lowering": ("native_lowering", "native_parfor_lowering", "strip_phis",
                       "ir_legalization", "nopython_backend"),
}  # fmt: skip


def phase_of(pass_name: str) -> str:
    for phase, names in PHASES.items():
        if pass_name in names:
            return phase
    return "other"


class Recorder:
    """Exclusive seconds per (function, pass) and per LLVM-lock span, from numba's events."""

    def __init__(self) -> None:
        self.stack: list[list] = []  # [kind, label, start, nested seconds]
        self.by_pass: dict[tuple[str, str], float] = defaultdict(float)
        self.llvm: dict[str, float] = defaultdict(float)
        self.compiles: dict[str, int] = defaultdict(int)
        self.ir_copies: dict[str, int] = defaultdict(int)
        self.compile_total: dict[str, float] = defaultdict(float)

    def _begin(self, kind: str, label) -> None:
        self.stack.append([kind, label, time.process_time(), 0.0])

    def _end(self) -> tuple[str, object, float, float]:
        kind, label, start, nested = self.stack.pop()
        total = time.process_time() - start
        if self.stack:
            self.stack[-1][3] += total
        return kind, label, total, total - nested

    def _current_function(self) -> str:
        for kind, label, _, _ in reversed(self.stack):
            if kind == "pass":
                return label[0]
        return "(outside any pass)"

    def on_compile(self, ev) -> None:
        function = ev.data["dispatcher"].py_func
        # a parallel loop's generated kernel has no module
        module = (function.__module__ or "").removeprefix("ua_env.")
        name = f"{module}.{function.__qualname__}"
        if ev.is_start:
            self.compiles[name] += 1
            self._begin("compile", name)
        else:
            _, _, total, exclusive = self._end()
            self.compile_total[name] += total
            # the dispatcher's own bookkeeping outside passes (cache write, ...)
            self.by_pass[(name, "(dispatcher)")] += exclusive

    def on_pass(self, ev) -> None:
        qualname = ev.data["qualname"]
        module = (ev.data["module"] or "").removeprefix("ua_env.")
        function = f"{module}.{qualname}"
        pass_name = ev.data["name"].split(" [")[0]
        if ev.is_start:
            if pass_name == "translate_bytecode":
                self.ir_copies[function] += 1
            self._begin("pass", (function, pass_name))
        else:
            _, label, _, exclusive = self._end()
            self.by_pass[label] += exclusive

    def on_llvm(self, ev) -> None:
        if ev.is_start:
            self._begin("llvm", self._current_function())
        else:
            _, label, _, exclusive = self._end()
            self.llvm[label] += exclusive


def _listener(callback):
    from numba.core import event

    class Listener(event.Listener):
        def on_start(self, ev):
            callback(ev)

        def on_end(self, ev):
            callback(ev)

    return Listener()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("families", nargs="*", help="family names of ua_env.warmup (default all)")
    parser.add_argument("--top", type=int, default=30, help="functions shown (default 30)")
    parser.add_argument("--keep-cache", action="store_true",
                        help="use the normal numba cache instead of an empty one")  # fmt: skip
    args = parser.parse_args(argv)
    if not args.keep_cache:
        # Before numba is imported: ua_env.physics.jit leaves a user's NUMBA_CACHE_DIR alone.
        os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="ua-env-profile-")

    from numba.core import event

    from ua_env.physics import compile_notice
    from ua_env.warmup import FAMILIES

    known = {name: warm for name, _, warm in FAMILIES}
    chosen = args.families or list(known)
    unknown = [name for name in chosen if name not in known]
    if unknown:
        parser.error(f"unknown family {unknown[0]!r}; the families are {', '.join(known)}")

    recorder = Recorder()
    event.register("numba:compile", _listener(recorder.on_compile))
    event.register("numba:run_pass", _listener(recorder.on_pass))
    event.register("numba:llvm_lock", _listener(recorder.on_llvm))

    print(f"{'family':<22}{'wall s':>9}{'CPU s':>9}{'compiles':>10}")  # compiled specialisations
    total_wall = total_cpu = 0.0
    for name in chosen:
        before = sum(recorder.compiles.values())
        wall, cpu = time.perf_counter(), time.process_time()
        with compile_notice.silenced():
            known[name]()
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        total_wall += wall
        total_cpu += cpu
        print(f"{name:<22}{wall:>9.1f}{cpu:>9.1f}{sum(recorder.compiles.values()) - before:>10}")
    print(f"{'all':<22}{total_wall:>9.1f}{total_cpu:>9.1f}{sum(recorder.compiles.values()):>10}")

    phases: dict[str, float] = defaultdict(float)
    passes: dict[str, float] = defaultdict(float)
    per_function: dict[str, float] = defaultdict(float)
    for (function, pass_name), seconds in recorder.by_pass.items():
        phases[phase_of(pass_name)] += seconds
        passes[pass_name] += seconds
        per_function[function] += seconds
    for function, seconds in recorder.llvm.items():
        phases["LLVM (optimise, machine code)"] += seconds
        per_function[function] += seconds
    measured = sum(phases.values()) or 1.0
    print(f"\n{'phase (exclusive)':<32}{'seconds':>9}{'share':>8}")
    for phase, seconds in sorted(phases.items(), key=lambda kv: -kv[1]):
        print(f"{phase:<32}{seconds:>9.1f}{seconds / measured:>8.1%}")
    print(f"\n{'pass (exclusive), top 8':<32}{'seconds':>9}{'share':>8}")
    for pass_name, seconds in sorted(passes.items(), key=lambda kv: -kv[1])[:8]:
        print(f"{pass_name:<32}{seconds:>9.1f}{seconds / measured:>8.1%}")

    print(f"\n{'function':<46}{'compiles':>9}{'IR copies':>10}{'excl s':>8}{'llvm s':>8}"
          f"{'share':>7}{'incl s':>8}")  # fmt: skip
    for function, seconds in sorted(per_function.items(), key=lambda kv: -kv[1])[: args.top]:
        print(f"{function[-45:]:<46}{recorder.compiles.get(function, 0):>9}"
              f"{recorder.ir_copies.get(function, 0):>10}{seconds:>8.1f}"
              f"{recorder.llvm.get(function, 0.0):>8.1f}{seconds / measured:>7.1%}"
              f"{recorder.compile_total.get(function, 0.0):>8.1f}")  # fmt: skip
    print("\nexcl s: the function's own passes and LLVM work; incl s: its compiles with "
          "everything they compiled inside")
    return 0


if __name__ == "__main__":
    sys.exit(main())
