"""The same numbers on any x86-64 CPU with AVX2: committed checksums and returns, checked here.

The smoke dataset's identity and episode returns, and the per-evaluation returns of
`train.py experiment=smoke` for BC, ACT and DAgger, were made under the pinned CPU numerics
(`bimanual.cpu_numerics`) and are held below to the last bit. Any machine that runs the suite
checks them: one that disagrees fails with what differs. The second BC run disables numpy's
AVX-512 kernels from outside, as an AVX2-only CPU has none: an AVX-512 machine that passes both
checks for an AVX2 one. Remade only when the code changes a number on purpose (then say why in
the commit); `python tests/test_reference_numbers.py` prints the current values.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from helpers import train  # noqa: E402

from bimanual import cpu_numerics  # noqa: E402
from bimanual.dataset import load_dataset  # noqa: E402

# repr() of every float: exact, and readable in a diff
DATASET = {
    "identity": "ba3e263d4c14803d73e211e980644b9c452f00952a1419a3fe02892369faac4d",
    "returns": ["71.69791709255335", "74.17155705921822"],
}
EVALUATIONS = {
    "bc": [["-2.09999455974976", "0.39578797110176817"],
           ["-2.869808359352632", "0.012240561960126684"]],
    "act": [["-1.5857725610725737", "0.6717299023046762"], ["-1.7902884457734558", "0.0"]],
    "dagger": [["-2.5411373620243083", "0.5573839902731307"],
               ["-2.5295421552761326", "0.1788843580230974"]],
}
AVX2_ONLY = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"}


def smoke(algo: str, root: Path, extra_env: dict | None = None) -> dict:
    """Run the README's smoke command for `algo` and read back what is held above. The child
    gets none of the pin's variables from this process (which pinned itself): train.py must
    pin its own numerics."""
    env_before = dict(os.environ)
    os.environ.clear()
    os.environ.update(cpu_numerics.without_pin(env_before), **(extra_env or {}))
    try:
        r = train([f"algo={algo}", f"hydra.run.dir={root}/run-{algo}", "progress=false"], root,
                  timeout=900)
    finally:
        os.environ.clear()
        os.environ.update(env_before)
    assert r.returncode == 0, r.stderr[-3000:]
    results = json.loads((root / f"run-{algo}" / "results.json").read_text())
    folder = root / "ds" / "reference" / "zero_noise" / "train"
    meta = json.loads((folder / "meta.json").read_text())
    return {"identity": load_dataset(folder).identity()["checksum"],
            "returns": [repr(x) for x in meta["returns"]],
            "evaluations": [[repr(e["return_mean"]), repr(e["return_se"])]
                            for e in results["evaluations"]],
            "pinned": results["code"][-1]["numerics"]["pinned"],
            "results_identity": results["dataset_identity"]["checksum"]}


def check(got: dict, algo: str) -> None:
    assert got["pinned"], "the run's record says its CPU numerics were not pinned"
    differ = []
    if got["identity"] != DATASET["identity"]:
        differ.append(f"smoke dataset identity {got['identity']} (held: {DATASET['identity']})")
    if got["returns"] != DATASET["returns"]:
        differ.append(f"smoke dataset returns {got['returns']} (held: {DATASET['returns']})")
    if got["evaluations"] != EVALUATIONS[algo]:
        differ.append(f"{algo} evaluations (mean, se) {got['evaluations']} "
                      f"(held: {EVALUATIONS[algo]})")
    assert not differ, "this machine does not give the committed numbers: " + "; ".join(differ)
    assert got["results_identity"] == got["identity"]


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("reference-numbers")


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["bc", "act", "dagger"])
def test_smoke_runs_give_the_committed_numbers(algo, root):
    check(smoke(algo, root), algo)


@pytest.mark.slow
def test_the_same_numbers_without_numpys_avx512_kernels(tmp_path):
    check(smoke("bc", tmp_path, AVX2_ONLY), "bc")


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for name in EVALUATIONS:
            got = smoke(name, Path(tmp))
            print(name, json.dumps(got))
