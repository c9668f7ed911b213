"""`python -m evpowertrain` is the `evpt` command."""

from evpowertrain.cli import main

main()
