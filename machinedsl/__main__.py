from machinedsl.cli import main

raise SystemExit(main())
