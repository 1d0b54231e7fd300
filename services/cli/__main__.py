"""`python -m services.cli ...`: how `blimp sim` and the tests start the services."""

from services.cli import main

if __name__ == "__main__":
    main()
