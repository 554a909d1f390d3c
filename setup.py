"""build_ext for `pip install .`: the project's CMake builds the module.

Configures the sources in the build_temp folder (Release, warnings not
errors, no tests or benchmarks, this interpreter), builds the target
biasreg_python and puts the module and its stub biasreg.pyi where setuptools
collects the wheel.  CMAKE_BUILD_PARALLEL_LEVEL sets the jobs (default: the
processors); BIASREG_CMAKE_ARGS adds configure arguments.
"""
import glob
import os
import re
import shlex
import shutil
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = os.path.dirname(os.path.abspath(__file__))


def project_version():
    with open(os.path.join(ROOT, "CMakeLists.txt"), encoding="utf-8") as f:
        return re.search(r"project\(biasreg VERSION ([0-9.]+)", f.read()).group(1)


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        target = os.path.abspath(self.get_ext_fullpath(ext.name))
        build = os.path.join(os.path.abspath(self.build_temp), "cmake")
        configure = ["cmake", "-S", ROOT, "-B", build, "-DCMAKE_BUILD_TYPE=Release",
                     "-DBIASREG_WERROR=OFF", "-DBIASREG_BUILD_TESTS=OFF",
                     "-DBIASREG_BUILD_BENCH=OFF", "-DBIASREG_BUILD_PYTHON=ON",
                     f"-DPython3_EXECUTABLE={sys.executable}",
                     *shlex.split(os.environ.get("BIASREG_CMAKE_ARGS", ""))]
        jobs = os.environ.get("CMAKE_BUILD_PARALLEL_LEVEL", str(os.cpu_count() or 1))
        subprocess.run(configure, check=True)
        subprocess.run(["cmake", "--build", build, "--target", "biasreg_python", "-j", jobs],
                       check=True)
        built = glob.glob(os.path.join(build, "python", "biasreg*.so"))
        if len(built) != 1:
            raise RuntimeError(f"expected one built module in {build}/python, found {built}")
        os.makedirs(os.path.dirname(target), exist_ok=True)
        shutil.copyfile(built[0], target)
        shutil.copyfile(os.path.join(ROOT, "python", "biasreg.pyi"),
                        os.path.join(os.path.dirname(target), "biasreg.pyi"))


setup(version=project_version(), ext_modules=[Extension("biasreg", sources=[])],
      cmdclass={"build_ext": CMakeBuild})
