"""One version: orient.__version__, `orient --version` and project(VERSION) in CMakeLists.txt agree."""

import re
import subprocess

import pytest

import orient
from conftest import REPO, cli_path


def cmake_project_version():
    text = (REPO / "CMakeLists.txt").read_text()
    match = re.search(r"project\(orient VERSION ([0-9]+\.[0-9]+\.[0-9]+)", text)
    assert match, "project(orient VERSION x.y.z) not found in CMakeLists.txt"
    return match.group(1)


def test_python_version_is_cmake_project_version():
    assert orient.__version__ == cmake_project_version()
    assert orient._orient.__version__ == orient.__version__


def test_cli_version_is_python_version():
    exe = cli_path()
    if not exe.exists():
        pytest.skip(f"orient CLI not built ({exe})")
    proc = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"orient {orient.__version__}"
