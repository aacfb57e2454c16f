from t2r_core.cli import main

main()
