"""epid 0.1's improved I-PD: what its checks drive (checks); its C is the paper's templates."""
