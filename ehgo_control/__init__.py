"""The paper's robust output-feedback controller (backstepping + EHGO) and its tooling."""
