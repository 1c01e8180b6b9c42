# PyInstaller one-folder spec: `pyinstaller packaging/toonstudio.spec` (packaging/build.sh runs it).
# The program is dist/toonstudio/toonstudio; everything it needs is beside it in _internal/.
from PyInstaller.utils.hooks import collect_data_files, collect_submodules

HERE = SPECPATH  # noqa: F821 - set by PyInstaller
ROOT = f"{HERE}/.."

hidden = [
    "toonstudio.ui.render_process",             # run as a module: `toonstudio -m toonstudio.ui.render_process`
    *collect_submodules("glcontext"),           # moderngl picks its EGL or X11 backend at run time
    *collect_submodules("moderngl"),
    *collect_submodules("imageio.plugins"),     # imageio finds its GIF and ffmpeg plugins by name
]
datas = [
    (f"{ROOT}/toonstudio/data", "toonstudio/data"),   # the sample and the icons (importlib.resources)
    *collect_data_files("imageio_ffmpeg"),      # its ffmpeg binary, for MP4 turntables
    *collect_data_files("psd_tools"),
]

a = Analysis(
    [f"{HERE}/entry.py"],
    pathex=[ROOT],
    hiddenimports=hidden,
    datas=datas,
    # STEP and IGES export (Open CASCADE, the [cad] extra) stays out: 800 MB with its VTK
    excludes=["OCP", "vtkmodules", "vtk", "matplotlib", "tkinter", "IPython", "pytest", "hypothesis",
              "geomdl", "trimesh", "shapely"],
    noarchive=False,
)
pyz = PYZ(a.pure)
exe = EXE(pyz, a.scripts, [], exclude_binaries=True, name="toonstudio", console=True, strip=False, upx=False)
coll = COLLECT(exe, a.binaries, a.datas, strip=False, upx=False, name="toonstudio")
