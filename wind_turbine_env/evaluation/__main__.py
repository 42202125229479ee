"""``python -m wind_turbine_env.evaluation`` = ``wtw-evaluate``."""
from .cli import main

raise SystemExit(main())
