from toonstudio.cli import main

raise SystemExit(main())
