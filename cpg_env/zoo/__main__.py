"""``python -m cpg_env.zoo ...``, the old name of ``python -m agents.zoo ...`` (kept for saved commands)."""

from agents.zoo.__main__ import main

if __name__ == "__main__":
    main()
