# The outdoor baselines on bag-of-words retrieval with Hamming embedding (the Disloc family of
# thesis Sec. 3.3.1; configs/train-bow, configs/retrieve/bow.toml), RootSIFT spatial re-ranking:
#   BoW-NN  pose of the top retrieved database image
#   BoW-SR  pose of the top database image after spatial re-ranking
METHODS += BoW-NN=$(RUN)/bow/rerank.nn.txt BoW-SR=$(RUN)/bow/rerank.sr.txt
