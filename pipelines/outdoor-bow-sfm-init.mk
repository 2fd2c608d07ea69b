# SR-SfM init. (thesis Tab. 3.2) on the BoW/HE shortlist — the thesis's "Disloc (SR-SfM
# init.)": database images around the BoW-SR pose fixed at their known poses, the query
# registered by COLMAP; SR fallback. Use with outdoor-bow.
METHODS += BoW-SR-SfM-init=$(RUN)/bow/lr-sfm-init.5dof.txt
