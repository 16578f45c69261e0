"""``python -m popbal.fields DIRECTORY``: regenerate the stored default field."""

from popbal.fields.default import main

raise SystemExit(main())
