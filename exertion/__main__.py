from exertion.cli import main

main()
