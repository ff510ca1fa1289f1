from services.foxglove_bridge import main

raise SystemExit(main())
