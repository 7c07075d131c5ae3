"""Packaging glue that pyproject.toml cannot express: the default project inside the wheel.

The repository keeps ``models_src/``, ``scenarios/`` and ``tests/golden/`` at its top level
(where the editable install and the tests use them). A built wheel (``pip install .``,
``python -m build``) carries a copy of them as ``cyclo_cosim/default_project/`` — the
bundled default project that ``cyclo_cosim.paths`` falls back to outside a checkout. Every
file is copied except ``__pycache__``/``*.pyc`` (which the build hash ignores too), so the
copy hashes like the checkout and the FMUs built from either are byte-identical.
"""
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
PROJECT_PARTS = ("models_src", "scenarios", "tests/golden")


class build_py_with_project(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # the editable install uses the checkout itself
        target = Path(self.build_lib) / "cyclo_cosim" / "default_project"
        shutil.rmtree(target, ignore_errors=True)
        for part in PROJECT_PARTS:
            for f in sorted((HERE / part).rglob("*")):
                if "__pycache__" in f.parts or f.suffix == ".pyc" or not f.is_file():
                    continue
                dst = target / part / f.relative_to(HERE / part)
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(f, dst)


setup(cmdclass={"build_py": build_py_with_project})
