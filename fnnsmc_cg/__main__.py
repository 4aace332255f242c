from fnnsmc_cg.cli import main

raise SystemExit(main())
