names: [PFM-1, PMA-3, PMN-2, PMA-2]
