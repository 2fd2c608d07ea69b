# Outdoor baselines of thesis Sec. 3.4.1 on a geotagged 2D database: DenseVLAD retrieval
# (top-200, thesis Sec. 3.4, configs/retrieve/densevlad.toml), RootSIFT spatial re-ranking.
#   NN  pose of the top retrieved database image
#   SR  pose of the top database image after spatial re-ranking
METHODS += NN=$(RUN)/densevlad/rerank.nn.txt SR=$(RUN)/densevlad/rerank.sr.txt
