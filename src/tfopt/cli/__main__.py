from tfopt.cli.main import main

if __name__ == "__main__":  # not when a spawned worker (tfopt warmup) imports it
    main()
