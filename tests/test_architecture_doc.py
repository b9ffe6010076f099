"""docs/ARCHITECTURE.md names only what exists: every file path and package name it gives in
backticks (paths from the repository root or inside a package, globs allowed)."""
import glob
import os
import re

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOC = os.path.join(REPO, "docs", "ARCHITECTURE.md")
EXTENSIONS = (".py", ".md", ".yaml", ".txt", ".sh", ".launch", ".test", ".ino", ".rviz", ".bash", ".xml")
PACKAGES = {d for d in os.listdir(os.path.join(REPO, "src")) if os.path.isfile(os.path.join(REPO, "src", d, "package.xml"))}


def quoted():
    with open(DOC, encoding="utf-8") as f:
        return sorted(set(re.findall(r"`([^`\s]+)`", f.read())))


def is_path(token):
    return (re.fullmatch(r"[\w.\-/*]+", token) is not None and not token.startswith(("/", "../"))
            and ("/" in token or token.endswith(EXTENSIONS) or token in ("Makefile", "CMakeLists.txt")))


def is_package_name(token):
    return re.fullmatch(r"(modbot_\w+|\w+_msgs)(\.\w+)*", token) is not None


def exists(path):
    return bool(glob.glob(os.path.join(REPO, path)) or glob.glob(os.path.join(REPO, "src", "**", path), recursive=True)
                or glob.glob(os.path.join(REPO, "tests", "**", path), recursive=True))


PATHS = [t for t in quoted() if is_path(t)]
NAMES = [t for t in quoted() if is_package_name(t) and not is_path(t)]


def test_the_doc_names_paths_and_packages():
    assert "modbot_program" in NAMES and "tests/test_packages.py" in PATHS


@pytest.mark.parametrize("path", PATHS)
def test_path_exists(path):
    assert exists(path), f"docs/ARCHITECTURE.md names `{path}`, which is not in the repository"


@pytest.mark.parametrize("name", NAMES)
def test_package_exists(name):
    package, *rest = name.split(".")
    assert package in PACKAGES, f"docs/ARCHITECTURE.md names package `{package}`, which is not in src/"
    module = os.path.join(REPO, "src", package, "src", package, *rest[:1])
    compiled = rest and os.path.isfile(os.path.join(REPO, "src", package, "src", rest[0] + ".cpp"))   # modbot_kdl._kdl
    assert not rest or os.path.isdir(module) or os.path.isfile(module + ".py") or compiled, \
        f"docs/ARCHITECTURE.md names `{name}`: no module {'.'.join([package] + rest[:1])}"
