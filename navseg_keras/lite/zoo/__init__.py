"""The shipped models as data: saved_models/zoo.yaml read and checked (catalog), the cards, index and
README table rendered from it (catalog, report), the entries reproduction scripts stage (entries),
and ``navseg zoo`` (command)."""
