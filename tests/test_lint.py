"""ruff over every Python file of the repository (settings in pyproject.toml)."""
import pathlib
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    ruff = pathlib.Path(sys.executable).with_name('ruff')
    result = subprocess.run([str(ruff), 'check', '--no-cache', str(REPO)], cwd=REPO,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
