"""Neural-network building blocks of TC-FMP: 1-D conditional U-Net, encoders, embeddings."""
