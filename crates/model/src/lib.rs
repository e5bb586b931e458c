//! burn modules of the Meta-Explore agent (Sec. 3.2). Implemented in its own issue.
