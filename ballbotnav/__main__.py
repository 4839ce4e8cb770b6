"""``python -m ballbotnav`` runs the command line."""

from ballbotnav.cli.app import main

main()
