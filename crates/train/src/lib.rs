//! The hierarchical agent, DAgger, A2C and evaluation (Sec. 3.2-3.4). Implemented in its own issue.
