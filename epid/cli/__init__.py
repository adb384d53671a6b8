"""The command line. ``epid.cli.app`` holds the Typer app; :func:`main` is the entry point.

Nothing is imported here at import time: the console script imports this package first,
and :func:`main` imports the app inside its ``try``, so a Ctrl-C while the app is still
loading ends quietly (``epid: interrupted``, exit code 130) instead of with a traceback.
(The few milliseconds before this package is imported belong to the interpreter's own
start-up and the console-script wrapper, which no package can guard.)

:func:`main` also runs OpenBLAS (numpy's linear algebra from PyPI) on one thread, unless
the user chose a thread count (``OPENBLAS_NUM_THREADS``, ``GOTO_NUM_THREADS`` or
``OMP_NUM_THREADS`` set): epid's matrices have a few columns, too few for threads to
pay, while starting OpenBLAS's thread pool when numpy is imported cost 0.03 s of CPU and
up to 0.1 s of wall time on a loaded 2-core machine (``epid fit-step`` on a 1,000,000-row
log: 0.51 -> 0.49 s CPU, medians of 9 paired runs, the fit itself no slower). One thread
also keeps the order of the sums inside BLAS the same whatever the machine's core count.
It must be set before numpy is imported, hence here; ``import epid`` as a library
changes nothing.

When the command is done, :func:`main` freezes the garbage collector's objects
(``gc.freeze()``): the interpreter's shutdown then skips its collections over the tens of
thousands of objects the imports made, 0.02 s of CPU at the end of every command
(``epid fit-step`` on the 1,000,000-row log: 0.40 -> 0.38 s CPU, medians of 15 paired
runs). Objects still in reference cycles at exit are left to the operating system, whose
finalizers Python does not promise at exit anyway; every file epid writes is closed by
its ``with`` block, and atexit handlers run as before.
"""

__all__ = ["app", "main"]

_BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def main():  # noqa: ANN201 (no typing import here: see the module docstring)
    """Entry point of the ``epid`` console script and of ``python -m epid``."""
    import gc
    import os
    import sys

    if not any(os.environ.get(k) for k in _BLAS_THREADS):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"  # see the module docstring
    try:
        from epid.cli.app import app_for, completion_problem

        problem = completion_problem(sys.argv[1:])
        if problem:
            sys.stderr.write(f"epid: error: {problem}\n")
            sys.exit(2)
        app_for(sys.argv[1:])(prog_name="epid")  # only the command's own module
    except KeyboardInterrupt:
        sys.stderr.write("epid: interrupted\n")
        sys.exit(130)
    except RuntimeError as exc:
        # a Ctrl-C while an import creates a class: Python 3.11 wraps what __set_name__
        # raised ("Error calling __set_name__ on 'cached_property' instance ...")
        if not isinstance(exc.__cause__, KeyboardInterrupt):
            raise
        sys.stderr.write("epid: interrupted\n")
        sys.exit(130)
    finally:
        gc.freeze()  # see the module docstring


def __getattr__(name):  # noqa: ANN001, ANN202 (``from epid.cli import app``, on first use)
    if name == "app":
        from epid.cli.app import app

        return app
    raise AttributeError(f"module 'epid.cli' has no attribute {name!r}")
