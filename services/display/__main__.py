from services.display import main

raise SystemExit(main())
