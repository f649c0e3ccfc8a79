"""The `deeptrack` command line: Typer commands that parse options and call the library.

OpenCV prints its warnings (a file it could not open, a codec it lacks) straight to the terminal,
before the command's own one-line error about the same problem; the commands check those cases
themselves, so OpenCV is told to print errors only, in this process and the workers it starts.
"""

import os

os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
