"""The live side: sessions run by the operator, the servo child process and its links to the store (docs/architecture.md)."""
