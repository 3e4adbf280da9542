from vaeloco.cli import main

main()
