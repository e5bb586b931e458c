//! Scene Object Spectrum (Sec. 3.3). Implemented in its own issue.
