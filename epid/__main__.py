"""``python -m epid`` runs the command line."""

from epid.cli import main

if __name__ == "__main__":
    main()
