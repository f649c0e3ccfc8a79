"""`python -m deeptrack_cli`: the `deeptrack` command, as torchrun starts it too (`torchrun -m deeptrack_cli train`)."""

from deeptrack_cli.cli.main import app

if __name__ == "__main__":
    app(prog_name="deeptrack")
