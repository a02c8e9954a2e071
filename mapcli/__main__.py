from mapcli.cli import main

main()
