"""The layout keeps its design: no import circle among the service's modules, the API process
never imports `nbar worker`'s module (chunk messages are sent by the actor's name), and the
tests import nothing from bench/."""

from __future__ import annotations

import ast
import subprocess
import sys

from service.launch import RUN_DIR
from tests.live_server import ROOT


def _imports() -> dict[str, set[str]]:
    """Each module of service/ -> the service modules it imports (anywhere in its file)."""
    graph: dict[str, set[str]] = {}
    for path in (ROOT / "service").rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        module = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        package = module if parts[-1] == "__init__" else module.rsplit(".", 1)[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
                found |= {base} | {f"{base}.{a.name}" for a in node.names}
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
        graph[module] = {m for m in found if m.startswith("service")}
    return {m: {d for d in deps if d in graph and d != m} for m, deps in graph.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                return stack[stack.index(d):] + [d]
            if d not in state and (found := visit(d)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_no_import_circle_among_the_service_modules():
    graph = _imports()
    assert len(graph) > 40 and "service.jobqueue.worker" in graph
    # packages import what they re-export, so a package and its own modules do not count as a circle
    modules = {m: {d for d in deps if not m.startswith(d + ".")} for m, deps in graph.items()}
    assert _cycle(modules) is None, " -> ".join(_cycle(modules) or [])


def test_the_api_process_never_imports_the_worker():
    code = ("import sys\n"
            "from fastapi.testclient import TestClient\n"
            "from service.app import create_app\n"
            "from service.settings import Settings\n"
            "with TestClient(create_app(Settings(workers=1, jobs_url='redis://127.0.0.1:1/0'))) as c:\n"
            "    assert c.get('/readyz').json()['jobs']['ready'] is False\n"
            "    assert c.get('/v1/jobs/' + '0' * 32).status_code == 503\n"
            "print(sorted(m for m in sys.modules if m.startswith('service.jobqueue')))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=RUN_DIR, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    loaded = out.stdout.strip().splitlines()[-1]
    assert "service.jobqueue.distributed" in loaded and "service.jobqueue.worker" not in loaded, loaded


def test_the_tests_import_nothing_from_bench():
    for path in (ROOT / "tests").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom | ast.Import):
                names = [node.module or ""] if isinstance(node, ast.ImportFrom) else [a.name for a in node.names]
                assert not any(n == "bench" or n.startswith("bench.") for n in names), f"{path.name} imports {names}"
