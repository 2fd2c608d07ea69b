# The outdoor baselines on a learned global descriptor (e.g. NetVLAD, thesis Sec. 3.3.1 [40])
# from a network the user supplies: LEARNED_MODEL=path/to/model.onnx (any format OpenCV DNN
# reads; preprocessing in configs/extract-learned/). vloc ships no weights.
#   Learned-NN  pose of the top retrieved database image
#   Learned-SR  pose of the top database image after spatial re-ranking
ifeq ($(LEARNED_MODEL),)
$(error pipeline outdoor-learned needs LEARNED_MODEL=path/to/model.onnx)
endif
METHODS += Learned-NN=$(RUN)/learned/rerank.nn.txt Learned-SR=$(RUN)/learned/rerank.sr.txt
