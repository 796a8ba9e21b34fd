"""The notebooks in notebooks/ run top to bottom on small results files made by the real CLI.

Each notebook (jupytext py:percent) is converted with jupytext and executed by nbclient in a
Jupyter kernel of this interpreter, with DRILLSWEEP_*_FILE pointing at the small files, MPLBACKEND
= Agg and a temporary working directory. A cell that raises fails the test; every notebook ends
with a cell of assertions that prints "all checks passed", which the test requires to see.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jupytext
import nbformat
import pytest
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
TIMEOUT = 180  # [s] per cell
KERNEL_NAME = "drillsweep-notebook-test"

#: Small results files: (file name, CLI arguments). Short spans and few points; the length file
#: has two WOBs restarted and followed, the frequency file two WOBs up and down; a 3 x 3 WOB x RPM
#: map, a 3 x 2 basins plane containing the zero start, 3 lengths x 4 starts of fractions, and
#: two rounds of edge tracking at 480 m.
FILES = {
    "DRILLSWEEP_LENGTH_FILE": ("length.h5", [
        "length", "--wob", "5000", "--wob", "10000", "--ldp", "700:900:50", "--ic", "both",
        "--t-end", "40", "--transient", "30", "--quiet"]),
    "DRILLSWEEP_FREQUENCY_FILE": ("frequency.h5", [
        "frequency", "--wob", "5000", "--wob", "10000", "--rpm", "20:60:10", "--direction", "both",
        "--t-end", "40", "--transient", "30", "--quiet"]),
    "DRILLSWEEP_TRAJECTORY_FILE": ("trajectory.h5", [
        "simulate", "--scenario", "stick-slip", "--sample-dt", "0.01"]),
    "DRILLSWEEP_MAP_FILE": ("map.h5", [
        "map", "--axis", "wob=5000:25000:10000", "--axis", "rpm=40:160:60",
        "--t-end", "30", "--transient", "20", "--quiet"]),
    "DRILLSWEEP_BASINS_FILE": ("basins.h5", [
        "basins", "--set", "l_dp=2690", "--wob", "5000", "--axis", "x=-0.004:0.004:0.004",
        "--axis", "x_dot=0:0.003:0.003", "--t-end", "30", "--transient", "20", "--quiet"]),
    "DRILLSWEEP_FRACTIONS_FILE": ("fractions.h5", [
        "fractions", "--wob", "5000", "--ldp", "2600:2800:100", "--samples", "4", "--seed", "3",
        "--t-end", "30", "--transient", "20", "--quiet"]),
    "DRILLSWEEP_EDGE_FILE": ("edge.h5", [
        "edge", "--wob", "5000", "--ldp", "480", "--rounds", "2", "--quiet", "--orbit",
        "0.0008876129798780993,0.012946809666441527,0.010462981482384524,3.0899944503171777"]),
}

#: Only warnings raised in this process by the Jupyter machinery (kernel start/stop, zmq).
pytestmark = [
    pytest.mark.filterwarnings("ignore::DeprecationWarning:jupyter_core"),
    pytest.mark.filterwarnings("ignore::DeprecationWarning:jupyter_client"),
    pytest.mark.filterwarnings("ignore::DeprecationWarning:nbclient"),
    pytest.mark.filterwarnings("ignore::DeprecationWarning:zmq"),
    pytest.mark.filterwarnings("ignore::ResourceWarning:zmq"),
    pytest.mark.filterwarnings("ignore:.*unclosed.*:ResourceWarning:asyncio"),
]


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> dict[str, str]:
    """{environment variable: path} of the small results files, made by `python -m drillsweep`."""
    where = tmp_path_factory.mktemp("notebook-results")
    paths = {}
    for variable, (name, args) in FILES.items():
        out = where / name
        flag = "--save" if args[0] == "simulate" else "--out"
        proc = subprocess.run([sys.executable, "-m", "drillsweep", *args, flag, str(out)],
                              cwd=where, capture_output=True, text=True, timeout=300, check=False)
        assert proc.returncode == 0, f"{' '.join(args)} failed:\n{proc.stdout}\n{proc.stderr}"
        assert out.is_file()
        paths[variable] = str(out)
    return paths


def _spec_runs_this_python(spec) -> bool:
    """True if the kernel spec starts this interpreter (jupyter_client maps 'python', 'python3'
    and 'pythonX.Y' in argv[0] to sys.executable)."""
    exe = spec.argv[0] if spec.argv else ""
    major, minor = sys.version_info[:2]
    if exe in ("python", f"python{major}", f"python{major}.{minor}"):
        return True
    return os.path.abspath(exe) == os.path.abspath(sys.executable)


@pytest.fixture(scope="module")
def kernel(tmp_path_factory) -> tuple[str, dict[str, str]]:
    """(kernel name, extra environment): 'python3' if it runs this interpreter, else a kernel spec
    written to a temporary JUPYTER_PATH that does (nothing is installed anywhere)."""
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        if _spec_runs_this_python(KernelSpecManager().get_kernel_spec("python3")):
            return "python3", {}
    except NoSuchKernel:
        pass
    root = tmp_path_factory.mktemp("jupyter")
    spec_dir = root / "kernels" / KERNEL_NAME
    spec_dir.mkdir(parents=True)
    (spec_dir / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python (drillsweep tests)", "language": "python"}))
    path = os.pathsep.join(p for p in (str(root), os.environ.get("JUPYTER_PATH", "")) if p)
    return KERNEL_NAME, {"JUPYTER_PATH": path}


def execute(nb, kernel, env: dict[str, str], cwd: Path, monkeypatch) -> None:
    """Run every cell of ``nb`` in a fresh kernel; raises CellExecutionError on the first error."""
    name, kernel_env = kernel
    for key, value in {**kernel_env, **env, "MPLBACKEND": "Agg"}.items():
        monkeypatch.setenv(key, value)  # the kernel inherits this process's environment
    client = NotebookClient(nb, kernel_name=name, timeout=TIMEOUT, allow_errors=False,
                            resources={"metadata": {"path": str(cwd)}})
    client.execute()


def stream_text(cell) -> str:
    """What a cell printed."""
    return "".join(o.get("text", "") for o in cell.get("outputs", [])
                   if o["output_type"] == "stream")


NOTEBOOK_FILES = sorted(p.name for p in NOTEBOOKS.glob("[0-9][0-9]_*.py"))


def test_the_notebooks_are_there():
    assert NOTEBOOK_FILES == ["01_scenarios.py", "02_length_sweep.py", "03_frequency_sweep.py",
                              "04_maps_and_basins.py"]


@pytest.mark.parametrize("name", NOTEBOOK_FILES)
def test_notebook_runs(name, results, kernel, tmp_path, monkeypatch):
    nb = jupytext.read(NOTEBOOKS / name)
    assert nb.metadata.get("jupytext", {}).get("text_representation", {}).get("format_name") \
        == "percent", "notebooks are kept in jupytext's py:percent format"
    execute(nb, kernel, results, tmp_path, monkeypatch)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert "all checks passed" in stream_text(code[-1]), "the final checks did not run"
    assert not list(tmp_path.iterdir()), "a notebook wrote into its working directory"


def test_a_failing_cell_fails(kernel, tmp_path, monkeypatch):
    """The harness reports an error in a cell (a broken notebook cannot pass silently)."""
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1"),
                                         nbformat.v4.new_code_cell("print(name_that_is_not_defined)")])
    with pytest.raises(CellExecutionError, match="name_that_is_not_defined"):
        execute(nb, kernel, {}, tmp_path, monkeypatch)
