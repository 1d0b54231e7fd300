"""The lab's commands of the `blimp` command line."""
