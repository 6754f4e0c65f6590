from tfopt.cli.main import main

main()
