"""What ships: the wheel that `docker/Dockerfile` builds holds every module of the tree, and the
installed `nbar` (`NBAR_BIN`, a fresh environment where `.ci/run` installs the built wheel, not
the source tree) imports nothing from the checkout and serves (with the compiled core: `/healthz`
says so), plans, runs jobs and batches from another working directory.

Without `NBAR_BIN` the installed-package tests skip, unless NBAR_REQUIRE_SHIPPED=1 (as `.ci/run`
sets), where they fail instead.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import httpx
import orjson
import pytest

from service.launch import RUN_DIR, free_port, nbar, start, start_redis, start_worker, stop
from tests.live_server import ROOT, dockerfile_sources

SHIPPED = os.environ.get("NBAR_BIN")
if SHIPPED is None and os.environ.get("NBAR_REQUIRE_SHIPPED") == "1":
    raise RuntimeError("NBAR_REQUIRE_SHIPPED=1 but NBAR_BIN (the installed wheel's nbar) is not set")
shipped = pytest.mark.skipif(SHIPPED is None, reason="NBAR_BIN is not set (the installed wheel's nbar; .ci/run sets it)")
PACKAGES = ("planner", "refine", "service")


def _tree_files() -> set[str]:
    """Every file of the three packages that the package must carry: modules, stubs and the viewer
    and the compiled core's Cython source (not what building it leaves in a checkout)."""
    found = set()
    for top in PACKAGES:
        for path in (ROOT / top).rglob("*"):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix not in (".pyc", ".so") \
                    and not (path.suffix == ".c" and path.with_suffix(".pyx").exists()):
                found.add(path.relative_to(ROOT).as_posix())
    return found


def _extensions() -> set[str]:
    """The compiled modules a wheel must carry, one per Cython source: their names' stems."""
    return {p.relative_to(ROOT).with_suffix("").as_posix() for top in PACKAGES for p in (ROOT / top).rglob("*.pyx")}


def test_the_wheel_the_image_builds_holds_every_module_of_the_tree(tmp_path):
    """Built as the image builds it: from what the Dockerfile copies, in a fresh folder."""
    src = tmp_path / "src"
    src.mkdir()
    for name in dockerfile_sources():
        (shutil.copytree if (ROOT / name).is_dir() else shutil.copy)(ROOT / name, src / name)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(tmp_path), str(src)],
                   check=True, capture_output=True)
    wheel = next(tmp_path.glob("nbar-*.whl"))
    names = {n for n in zipfile.ZipFile(wheel).namelist() if n.split("/", 1)[0] in PACKAGES}
    compiled = {n for n in names if n.endswith(".so")}
    names -= compiled
    tree = _tree_files()
    assert len(tree) > 60  # the three packages, not an empty glob
    assert tree - names == set(), f"{wheel.name} lacks {sorted(tree - names)}"
    assert names - tree == set(), f"{wheel.name} carries files the tree has not: {sorted(names - tree)}"
    assert {n.split(".", 1)[0] for n in compiled} == _extensions() == {"planner/_core"}, compiled  # the compiled core


def _python() -> Path:
    return Path(SHIPPED).parent / "python"  # type: ignore[arg-type]


@shipped
def test_the_installed_package_is_the_wheel_not_the_tree():
    """Every module of the tree imports from the installed environment, from another folder
    (a `__main__` module runs its command when imported: it is checked as a file)."""
    modules = sorted({p.removesuffix(".py").removesuffix("/__init__").replace("/", ".")
                      for p in _tree_files() if p.endswith(".py") and not p.endswith("/__main__.py")})
    code = ("import importlib, json, sys\n"
            f"print(json.dumps({{m: importlib.import_module(m).__file__ for m in {modules!r}}}))")
    out = subprocess.run([str(_python()), "-c", code], cwd=RUN_DIR, capture_output=True, text=True, timeout=300,
                         env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert out.returncode == 0, out.stderr[-2000:]
    files = json.loads(out.stdout)
    assert len(files) == len(modules) > 60
    inside = [f"{m}: {f}" for m, f in files.items() if Path(f).resolve().is_relative_to(ROOT)]
    assert inside == [], f"imported from the checkout, not the installed wheel: {inside[:5]}"


@shipped
def test_the_installed_nbar_serves_the_viewer_plans_and_runs_jobs(body):
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port), "--workers", "1"], port)
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60) as c:
            assert c.get("/healthz").json()["core"] == "compiled"  # the wheel's compiled core runs, not the references
            page = c.get("/")
            assert page.status_code == 200 and "<script" in page.text
            for asset in ("viewer.js", "api.js", "viewer.css"):
                assert c.get(f"/static/{asset}").status_code == 200, asset
            r = c.post("/v1/plan", json=body)
            assert r.status_code == 200 and r.json()["exists"] is True
            job = c.post("/v1/jobs", json={"operation": "plan", "request": body})
            assert job.status_code == 202
            st = c.get(job.json()["url"], params={"wait": 30}).json()
            assert st["status"] == "done", st
            assert c.get(job.json()["url"] + "/result").json()["path"] == r.json()["path"]
    finally:
        stop(proc)


@shipped
def test_the_installed_nbar_runs_a_batch_through_redis_with_nbar_worker(body):
    redis, url = start_redis()
    port = free_port()
    api = start([nbar(), "serve", "--port", str(port), "--workers", "1"], port, env={"NBAR_JOBS_URL": url})
    worker = start_worker(url, 1)
    try:
        items = [{**body, "max_step": 0.05 - 0.002 * k} for k in range(6)]
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60) as c:
            job = c.post("/v1/jobs", json={"operation": "batch", "request": {"operation": "plan", "items": items}}).json()
            st = c.get(job["url"], params={"wait": 60}).json()
            assert st["status"] == "done", st
            lines = [orjson.loads(x) for x in c.get(job["url"] + "/result", params={"format": "ndjson"}).content.splitlines()]
        assert [x["index"] for x in lines] == list(range(6)) and {x["status"] for x in lines} == {200}
    finally:
        stop(worker)
        stop(api)
        redis.terminate()
        redis.wait(10)


@shipped
def test_the_installed_cli_plans_and_batches_a_file(body, tmp_path):
    problem = tmp_path / "problem.json"
    problem.write_text(json.dumps(body))
    out = subprocess.run([nbar(), "plan", str(problem)], cwd=RUN_DIR, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-1000:]
    assert json.loads(out.stdout)["exists"] is True
    items = tmp_path / "items.json"
    items.write_text(json.dumps([body, {**body, "lengths": [1.0, 2.0]}]))
    out = subprocess.run([nbar(), "batch", str(items), "--workers", "1", "-o", str(tmp_path / "out.ndjson")], cwd=RUN_DIR,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-1000:]
    lines = [json.loads(x) for x in (tmp_path / "out.ndjson").read_text().splitlines()]
    assert [x["status"] for x in lines] == [200, 422]
