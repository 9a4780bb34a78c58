"""See a run: a self-contained HTML replay (also served live by ``rcmbench view``) and animations."""
