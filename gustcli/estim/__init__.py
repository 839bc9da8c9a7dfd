"""gustcli.estim"""
