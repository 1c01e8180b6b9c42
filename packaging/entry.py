"""The bundled program: `toonstudio ARGS` is the command, and `toonstudio -m MODULE ARGS` runs a
toonstudio module as `python -m MODULE ARGS` would.

The app starts its render process as `sys.executable -m toonstudio.ui.render_process FD`
(ui/render_process.py); in the bundle sys.executable is this program, not a Python.
"""
import runpy
import sys

if len(sys.argv) > 2 and sys.argv[1] == "-m" and sys.argv[2].startswith("toonstudio."):
    module = sys.argv[2]
    sys.argv = [sys.argv[0], *sys.argv[3:]]
    runpy.run_module(module, run_name="__main__", alter_sys=True)
else:
    from toonstudio.cli import main

    raise SystemExit(main())
