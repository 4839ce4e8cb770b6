"""``python -m ballbotnav`` runs the command line."""

from ballbotnav.cli.entry import main

main()
