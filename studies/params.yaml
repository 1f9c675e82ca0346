size: default        # the data size of the studies (paper: the paper's counts; run with the cluster launchers of "Beyond one machine")
