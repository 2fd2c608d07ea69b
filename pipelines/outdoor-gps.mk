# The outdoor baselines with a GPS prior (thesis Sec. 3.5.2, Fig. 3.6): retrieval restricted
# to database images within 100 m of the query's GNSS position (configs/retrieve/densevlad-gps.toml).
METHODS += NN-GPS=$(RUN)/densevlad-gps/rerank.nn.txt SR-GPS=$(RUN)/densevlad-gps/rerank.sr.txt
