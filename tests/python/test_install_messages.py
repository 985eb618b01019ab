"""What a user without the system libraries or without VTK Python is told."""

import subprocess
import sys

import grin


def test_grin_vtk_without_vtk_says_what_to_install():
    # A None entry in sys.modules makes `import vtkmodules` fail as on a machine without VTK.
    code = ("import sys; sys.modules['vtkmodules'] = None\n"
            "try:\n"
            "    import grin.vtk\n"
            "except ImportError as e:\n"
            "    print(e)\n"
            "else:\n"
            "    print('imported')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "pip install vtk" in out.stdout
    assert "pvpython" in out.stdout


def test_missing_system_library_names_the_debian_package():
    err = ImportError("libopenvdb.so.10.0: cannot open shared object file: No such file or directory")
    hint = grin._missing_library_hint(err)
    assert "libopenvdb.so.10.0" in hint and "apt-get install libopenvdb10.0" in hint
    err = ImportError("libtbb.so.12: cannot open shared object file: No such file or directory")
    assert "apt-get install libtbb12" in grin._missing_library_hint(err)
    # Another import failure is passed on as it is, without a guess at a package.
    assert grin._missing_library_hint(ImportError("No module named 'grin._native'")) == ""
